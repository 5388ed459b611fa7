"""Previews: the first overhead frame of each episode (green-screened), rendered in an env built here."""

from __future__ import annotations

import numpy as np

from ..benchmark.suites import Episode


def first_frames(episodes: list[Episode], env=None, log=None) -> list[np.ndarray]:
    """First observation (RGB uint8, 512x640, green-screened) of each episode."""
    from ..sim.env import PickEnv

    own = env is None
    env = env or PickEnv()
    frames = []
    try:
        for i, episode in enumerate(episodes):
            obs, _ = env.reset(options={"episode": episode.spec})
            frames.append(env.overhead_rgb(obs).copy())
            if log:
                log(f"[{i + 1}/{len(episodes)}] {episode.id}")
    finally:
        if own:
            env.close()
    return frames
