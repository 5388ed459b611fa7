"""One episode: the env at a protocol's frequencies, and a policy rolled out in it for one record's outcome.

``rollout`` resets the env to the episode's spec, asks the policy for one action a control step and returns
SIMPLER's value of ``success`` at the last step, whether the target was ever grasped (and ever grasped for 5
consecutive steps), whether it was lifted at the last step and the count of significantly-lifted steps. A
policy that raises, returns NaN or a wrong-shaped action fails the episode with the reason in ``error``
(``policy: ...``), and one that breaks its interface (``PolicyContractError``) stops the run; a simulator failure is recorded as ``simulator: ...`` with its traceback. The episode's
first frame (a small JPEG) and, when asked, its H.264 video are written as it runs.

Render only what is looked at: an env built with ``STATE_OBS_MODE`` simulates physics only, and the policy's
observation then has no ``rgb``; the physics, and so every outcome, is the same as with the image rendered. Such
an env renders the first frame once, on demand (``overhead_frame``), and a video needs the image observation.
"""

from __future__ import annotations

import time
import traceback
from pathlib import Path

import numpy as np

from ..benchmark.protocol import Protocol, horizon
from ..benchmark.records import IMAGE_OBS_MODE, STATE_OBS_MODE
from ..benchmark.suites import Episode
from ..policies.base import PolicyContractError
from .media import EpisodeVideo, save_thumbnail


def obs_mode_for(needs_image: bool, video: bool = False) -> str:
    """Render only what is looked at: the image observation for a policy that reads it or a video, else state."""
    return IMAGE_OBS_MODE if needs_image or video else STATE_OBS_MODE


def make_env(protocol: Protocol, obs_mode: str = IMAGE_OBS_MODE):
    """The pick env at the protocol's physics and control frequency, observing ``obs_mode``."""
    from ..sim.env import PickEnv

    return PickEnv(obs_mode=obs_mode, sim_config=dict(sim_freq=protocol.sim_freq, control_freq=protocol.control_freq))


def policy_image(env, obs):
    """The overhead image of an observation (uint8 512x640x3), or None for a state-only one."""
    if isinstance(obs, dict) and obs.get("sensor_data"):
        return env.overhead_rgb(obs)
    return None


def _one_line(error: BaseException) -> str:
    return f"{type(error).__name__}: " + " ".join(str(error).split())


def check_action(action) -> np.ndarray:
    """The policy's action as float64 (7,), or ValueError saying what is wrong with it."""
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"policy returned a non-numeric action of type {type(action).__name__}") from None
    if a.shape != (7,):
        raise ValueError(f"policy returned an action of shape {a.shape}, expected (7,)")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"policy returned a non-finite action {np.round(a, 4).tolist()}")
    return a


def _info_scalars(info: dict) -> dict:
    def scalar(v):
        return v.item() if hasattr(v, "item") else v

    out = {k: scalar(v) for k, v in info.items() if k not in ("episode_stats", "reconfigure")}
    out["episode_stats"] = {k: scalar(v) for k, v in info.get("episode_stats", {}).items()}
    return out


def failed_outcome(error: str) -> dict:
    """The outcome of an episode that could not run at all."""
    return dict(success=False, grasped=False, consecutive_grasp=False, lifted=False, n_lift_significant=0, steps=0,
                error=error, seconds=0.0)


def overhead_frame(env, obs) -> np.ndarray:
    """The overhead frame of this step: the observation's image, or rendered once when the env's observation has
    none (a state-only ``obs_mode``)."""
    rgb = policy_image(env, obs)
    return rgb if rgb is not None else np.asarray(env.render_rgb_array()[0].cpu())


def rollout(env, policy, episode: Episode, max_steps: int | None = None, video: Path | None = None,
            frame: Path | None = None) -> dict:
    """Run one episode of at most ``max_steps`` control steps (by default the benchmark protocol's); returns its
    outcome fields (success, grasped, ..., steps, seconds, error). Writes the first overhead frame to ``frame``
    (a small JPEG) and the episode's video (at the env's control frequency) to ``video`` when given."""
    max_steps = horizon() if max_steps is None else max_steps
    start = time.perf_counter()
    outcome = failed_outcome("")
    video = EpisodeVideo(video, fps=round(env.control_freq)) if video else None
    try:
        obs, info = env.reset(options={"episode": episode.spec})
        info = _info_scalars(info)
        rgb = policy_image(env, obs)
        if frame:
            save_thumbnail(frame, rgb if rgb is not None else overhead_frame(env, obs))
        if video:
            video.add(rgb if rgb is not None else overhead_frame(env, obs), episode.prompt, 0, None)
        _ask_policy(policy.reset, episode.prompt)
        for step in range(max_steps):
            observation = dict(instruction=episode.prompt, step=step, episode_index=episode.grid_index,
                               state=env.privileged_state())
            if rgb is not None:  # a state-only env renders nothing (the policy reads no image)
                observation["rgb"] = rgb
            action, terminate = _ask_policy(_next_action, policy, observation)
            obs, _, _, _, info = env.step(action)
            info = _info_scalars(info)
            outcome["steps"] = step + 1
            rgb = policy_image(env, obs)
            if video:
                video.add(rgb if rgb is not None else overhead_frame(env, obs), episode.prompt, step + 1, info)
            if terminate:
                break
    except PolicyFailure as err:
        outcome["error"] = f"policy: {err}"
    except PolicyContractError as err:  # no record for this episode: the run stops with this line
        raise PolicyContractError(f"{err} (in episode {episode.id}; the run stops, nothing is recorded for it)") from None
    except Exception as err:  # noqa: BLE001 - the simulator failed on this episode: record it, go on
        outcome["error"] = f"simulator: {_one_line(err)}"
        outcome["traceback"] = traceback.format_exc(limit=5)
    finally:
        if video:
            video.close()
    stats = info.get("episode_stats", {}) if outcome["steps"] else {}
    if outcome["steps"]:
        outcome.update(
            success=bool(info["success"]) and not outcome["error"],
            grasped=bool(stats.get("grasped", False)),
            consecutive_grasp=bool(stats.get("consec_grasp", False)),
            lifted=bool(info["lifted_object"]),
            n_lift_significant=int(stats.get("n_lift_significant", 0)),
        )
    outcome["seconds"] = round(time.perf_counter() - start, 3)
    return outcome


class PolicyFailure(RuntimeError):
    pass


def _ask_policy(call, *args):
    """``call(*args)``: a policy that fails fails its episode (``PolicyFailure``), not the run; one that breaks
    its interface (``PolicyContractError``, a bug in its code) stops the run."""
    try:
        return call(*args)
    except PolicyContractError:
        raise
    except Exception as err:  # noqa: BLE001
        raise PolicyFailure(_one_line(err)) from err


def _next_action(policy, observation) -> tuple[np.ndarray, bool]:
    return check_action(policy.act(observation)), bool(policy.should_terminate())
