"""One episode: the env at a protocol's frequencies, and a policy rolled out in it for one record's outcome.

``rollout`` resets the env to the episode's spec, asks the policy for one action a control step and returns
SIMPLER's value of ``success`` at the last step, whether the target was ever grasped (and ever grasped for 5
consecutive steps), whether it was lifted at the last step and the count of significantly-lifted steps. A
policy that raises, returns NaN or a wrong-shaped action fails the episode with the reason in ``error``
(``policy: ...``); a simulator failure is recorded as ``simulator: ...`` with its traceback. The episode's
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

from .preview import save_thumbnail
from .protocol import Protocol, horizon
from .suites import Episode


IMAGE_OBS_MODE = "rgb+segmentation"  # the overhead camera rendered and green-screened at every step
STATE_OBS_MODE = "state_dict"  # physics only: nothing rendered (``env.render_rgb_array()`` renders on demand)
OBS_MODE_LABELS = {IMAGE_OBS_MODE: "the camera rendered at every step",
                   STATE_OBS_MODE: "physics only (the first frame rendered once)"}


def obs_mode_for(needs_image: bool, video: bool = False) -> str:
    """Render only what is looked at: the image observation for a policy that reads it or a video, else state."""
    return IMAGE_OBS_MODE if needs_image or video else STATE_OBS_MODE


def make_env(protocol: Protocol, obs_mode: str = IMAGE_OBS_MODE):
    """The pick env at the protocol's physics and control frequency, observing ``obs_mode``."""
    from .env import PickEnv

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


class EpisodeVideo:
    """H.264 mp4 (plays in browsers) of the overhead camera as the policy saw it, with the prompt and the
    step's grasp / lift state; encoded by imageio-ffmpeg's ffmpeg."""

    def __init__(self, path: Path, fps: int):
        import cv2

        self.cv2 = cv2
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.writer = None
        self.fps = fps

    def add(self, rgb: np.ndarray, prompt: str, step: int, info: dict | None):
        import imageio_ffmpeg

        cv2 = self.cv2
        frame = np.array(rgb, dtype=np.uint8, order="C")  # a copy: the text is drawn on it
        if self.writer is None:
            h, w = frame.shape[:2]
            self.writer = imageio_ffmpeg.write_frames(str(self.path), (w, h), fps=self.fps, codec="libx264",
                                                      pix_fmt_out="yuv420p", quality=None, ffmpeg_log_level="error",
                                                      output_params=["-crf", "23", "-preset", "veryfast"])
            self.writer.send(None)  # start ffmpeg
        state = "" if info is None else (f"grasped {'yes' if info['is_grasped'] else 'no'}  "
                                         f"lifted {'yes' if info['lifted_object'] else 'no'}  "
                                         f"success {'yes' if info['success'] else 'no'}")
        for text, y in ((prompt, 28), (f"step {step}  {state}", frame.shape[0] - 14)):
            cv2.putText(frame, text, (10, y), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 4, cv2.LINE_AA)
            cv2.putText(frame, text, (10, y), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 1, cv2.LINE_AA)
        self.writer.send(frame)

    def close(self):
        if self.writer is not None:
            self.writer.close()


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
        try:
            policy.reset(episode.prompt)
        except Exception as err:  # noqa: BLE001 - a failing policy fails its episode, not the run
            raise PolicyFailure(_one_line(err)) from err
        for step in range(max_steps):
            observation = dict(instruction=episode.prompt, step=step, episode_index=episode.grid_index,
                               state=env.privileged_state())
            if rgb is not None:  # a state-only env renders nothing (the policy reads no image)
                observation["rgb"] = rgb
            try:
                action = check_action(policy.act(observation))
                terminate = bool(policy.should_terminate())
            except Exception as err:  # noqa: BLE001
                raise PolicyFailure(_one_line(err)) from err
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
