"""The probe's data: RGB-D pairs rendered from the benchmark's own scenes (the simulator's environment).

A fixed, seeded set of episodes of every suite (``RenderSettings``: ``episodes_per_suite`` drawn per suite, a
share of them held out), each reset exactly as the benchmark resets it and driven by the scripted oracle; at the
chosen control steps (0: the episode's start, then poses along the oracle's approach) the overhead camera's frame
is captured with its depth (``camera_rgbd``). One ``.npz`` per capture under ``samples/``, and ``dataset.json``
(settings, camera, samples) rewritten after every episode: an interrupted render resumes where it stopped, and a
folder of other settings is refused.
"""

from __future__ import annotations

import json
import os
import time
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..errors import RevlaError
from .dataset import FORMAT, MANIFEST, sample_id

ALL_SUITES = None  # every suite of scenes/suites.yaml


@dataclass(frozen=True)
class RenderSettings:
    suites: tuple[str, ...]
    episodes_per_suite: int = 8
    steps: tuple[int, ...] = (0, 3, 6, 9)
    test_fraction: float = 0.375
    seed: int = 0

    @classmethod
    def create(cls, suites=None, episodes_per_suite: int = 8, steps=(0, 3, 6, 9), test_fraction: float = 0.375,
               seed: int = 0) -> "RenderSettings":
        from ...benchmark import protocol
        from ...benchmark import suites as suite_table

        names = [s.name for s in suite_table.definitions()]
        groups = suite_table.groups()
        chosen = []
        for name in suites or names:
            if name in groups:
                chosen += [m for m in groups[name] if m not in chosen]
            elif name in names:
                chosen += [name] if name not in chosen else []
            else:
                raise RevlaError(f"unknown suite {name!r}; known: {', '.join(names + list(groups))}")
        steps = tuple(sorted(set(int(s) for s in steps)))
        horizon = protocol.horizon()
        if not steps or steps[0] < 0 or steps[-1] >= horizon:
            raise RevlaError(f"--steps must be control steps in [0, {horizon - 1}], got {list(steps)}")
        if not 0.0 < float(test_fraction) < 1.0:
            raise RevlaError(f"--test-fraction must be between 0 and 1, got {test_fraction}")
        if int(episodes_per_suite) < 2:
            raise RevlaError("--episodes-per-suite must be at least 2 (one to fit on, one to hold out)")
        for name in chosen:
            available = len(suite_table.episodes(name))
            if available < episodes_per_suite:
                raise RevlaError(f"suite {name} has {available} episodes, fewer than --episodes-per-suite "
                                 f"{episodes_per_suite}")
        return cls(tuple(chosen), int(episodes_per_suite), steps, float(test_fraction), int(seed))

    def as_dict(self) -> dict:
        out = asdict(self)
        out.update(suites=list(self.suites), steps=list(self.steps))
        return out

    def episodes(self) -> list[tuple[object, str]]:
        """(episode, "train" | "test") for every drawn episode, suite by suite, in episode order."""
        from ...benchmark import suites as suite_table

        out = []
        for suite in self.suites:
            items = suite_table.episodes(suite)
            rng = np.random.default_rng([self.seed, zlib.crc32(suite.encode())])
            drawn = sorted(rng.choice(len(items), self.episodes_per_suite, replace=False).tolist())
            n_test = min(self.episodes_per_suite - 1, max(1, round(self.test_fraction * self.episodes_per_suite)))
            held_out = set(rng.permutation(drawn)[:n_test].tolist())
            out += [(items[i], "test" if i in held_out else "train") for i in drawn]
        return out


def camera_rgbd(env) -> dict:
    """The overhead camera's frame as the policy sees it (green-screened) and the depth of the same capture.

    ``depth``: float32 (512, 640), metres along the optical axis (SAPIEN's camera-frame position texture, OpenGL
    axes, depth = -z; ManiSkill's ``get_obs(position=True)`` rounds the same values to int16 millimetres), 0 where
    no geometry is hit. ``rendered``: the pixels the green screen keeps (robot and objects: image and depth of the
    same geometry); elsewhere the image is SIMPLER's photo and the depth the simulated table and floor. ``table``:
    the table's pixels. What a ``PickEnv.overhead_rgbd()`` would return; built on the env's public API.
    """
    from ...sim.robot import CAMERA_UID

    rgb, rendered = env.overhead_frame()  # renders the current state and captures the camera
    camera = env.scene.sensors[CAMERA_UID]
    raw = camera.get_obs(rgb=False, depth=False, position=True, segmentation=True, apply_texture_transforms=False)
    position = raw["Position"][0].cpu().numpy()
    segmentation = raw["Segmentation"][0, ..., 1].cpu().numpy()  # actor-level ids (ManiSkill's default shader)
    depth = np.where(position[..., 3] < 1.0, -position[..., 2], 0.0).astype(np.float32)
    table_ids = np.ravel(env.table.per_scene_id.cpu().numpy())
    params = camera.get_params()
    return dict(rgb=np.asarray(rgb[0].cpu().numpy(), dtype=np.uint8), depth=np.maximum(depth, 0.0),
                rendered=np.asarray(rendered, dtype=bool), table=np.isin(segmentation, table_ids),
                intrinsic=params["intrinsic_cv"][0].cpu().numpy().astype(np.float64),
                extrinsic=params["extrinsic_cv"][0].cpu().numpy().astype(np.float64))


def render_dataset(folder, settings: RenderSettings, progress: bool = True, env=None) -> dict:
    """Render (or complete) the dataset of ``settings`` into ``folder``; returns a summary."""
    started = time.perf_counter()
    folder = Path(folder).expanduser()
    manifest = _existing_manifest(folder, settings)
    planned = settings.episodes()
    done = {s["episode_id"] for s in manifest["samples"]}
    todo = [(e, split) for e, split in planned if e.id not in done]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "samples").mkdir(exist_ok=True)
    own_env = env is None and bool(todo)
    if own_env:
        from ...benchmark import protocol
        from ...run.rollout import STATE_OBS_MODE, make_env

        env = make_env(protocol.default(), obs_mode=STATE_OBS_MODE)  # physics only; frames rendered on demand
    bar = _bar(len(todo), progress)
    try:
        for episode, split in todo:
            manifest["samples"] += _render_episode(env, episode, split, settings.steps, folder, manifest)
            _write_manifest(folder, manifest)
            bar.update()
    finally:
        bar.close()
        if own_env:
            env.close()
    order = {e.id: i for i, (e, _) in enumerate(planned)}
    manifest["samples"].sort(key=lambda s: (order.get(s["episode_id"], len(order)), s["step"]))
    _write_manifest(folder, manifest)
    return dict(folder=str(folder), samples=len(manifest["samples"]), episodes=len(planned), rendered=len(todo),
                cached=len(planned) - len(todo), seconds=time.perf_counter() - started)


def _render_episode(env, episode, split: str, steps, folder: Path, manifest: dict) -> list[dict]:
    from ...policies import make_policy

    oracle = make_policy("scripted")
    env.reset(options={"episode": episode.spec})
    oracle.reset(episode.prompt)
    samples = []
    for step in range(max(steps) + 1):
        if step in steps:
            capture = camera_rgbd(env)
            manifest.setdefault("camera", dict(intrinsic=capture["intrinsic"].tolist(), width=capture["rgb"].shape[1],
                                               height=capture["rgb"].shape[0]))
            sid = sample_id(episode.id, step)
            relative = f"samples/{sid}.npz"
            tmp = folder / f"{relative}.partial.npz"
            np.savez_compressed(tmp, rgb=capture["rgb"], depth=capture["depth"], rendered=capture["rendered"],
                                table=capture["table"], extrinsic=capture["extrinsic"])
            os.replace(tmp, folder / relative)
            samples.append(dict(id=sid, file=relative, episode_id=episode.id, suite=episode.suite,
                                target=episode.target, split=split, step=step, phase=oracle.phase))
        if step == max(steps):
            break
        observation = dict(instruction=episode.prompt, step=step, episode_index=episode.grid_index,
                           state=env.privileged_state())
        env.step(oracle.act(observation))
    return samples


def _existing_manifest(folder: Path, settings: RenderSettings) -> dict:
    path = folder / MANIFEST
    fresh = dict(format=FORMAT, settings=settings.as_dict(), samples=[], tool="ood-bench probe render")
    if not path.exists():
        if folder.is_dir() and any(p.name != "samples" for p in folder.iterdir()):
            raise RevlaError(f"--data {folder} is not empty and holds no probe dataset ({MANIFEST}); choose another "
                             f"folder")
        return fresh
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise RevlaError(f"{path} is unreadable ({err}); remove the folder to render again") from None
    if manifest.get("settings") != settings.as_dict():
        raise RevlaError(f"--data {folder} holds a dataset of other settings ({json.dumps(manifest.get('settings'))}); "
                         f"use another folder or the same settings")
    complete = [s for s in manifest["samples"] if (folder / s["file"]).is_file()]
    by_episode = {}
    for s in complete:
        by_episode.setdefault(s["episode_id"], []).append(s)
    manifest["samples"] = [s for e in by_episode.values() if len(e) == len(settings.steps) for s in e]
    return manifest


def _write_manifest(folder: Path, manifest: dict) -> None:
    from importlib.metadata import version as installed_version

    manifest["ood_bench_version"] = installed_version("ood-bench")
    tmp = folder / f"{MANIFEST}.partial"
    tmp.write_text(json.dumps(manifest, indent=1) + "\n")
    os.replace(tmp, folder / MANIFEST)


def _bar(total: int, progress: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc="render episodes", unit="episode", disable=not progress or not total)
