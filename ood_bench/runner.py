"""Rollouts: run a policy on a suite's episodes and record one result per episode, resumably, in parallel.

Each episode runs for the benchmark's horizon (``scenes/suites.yaml``, SIMPLER's TimeLimit) or until the
policy predicts termination; its record holds SIMPLER's value of ``success`` at the last step, whether the
target was ever grasped (and ever grasped for 5 consecutive steps), whether it was lifted at the last step,
and the count of significantly-lifted steps. A policy that raises, returns NaN or a wrong-shaped action fails that episode
with the reason recorded; the run goes on.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

import numpy as np

from . import paths, preview, protocol
from .records import RunError, RunStore, frame_path, video_path
from .suites import Episode


@dataclass
class RunConfig:
    policy: str
    suite: str
    episodes: list[Episode]
    results_root: Path = field(default_factory=paths.results_root)
    run_name: str | None = None
    selection: dict = field(default_factory=dict)  # the filters that chose ``episodes`` (part of the run's identity)
    workers: int = 1
    video: bool = False
    overwrite: bool = False
    checkpoint: str | None = None
    policy_overrides: dict = field(default_factory=dict)
    max_steps: int = field(default_factory=protocol.horizon)
    progress: bool = True

    @property
    def folder(self) -> Path:
        return self.results_root / (self.run_name or default_run_name(self.policy, self.suite, self.selection))


def default_run_name(policy: str, suite: str, selection: dict) -> str:
    name = re.sub(r"[^A-Za-z0-9_.-]+", "-", f"{policy}__{suite}").strip("-")
    if selection:
        digest = hashlib.sha1(json.dumps(selection, sort_keys=True).encode()).hexdigest()[:8]
        name += f"__{digest}"
    return name


def software_versions() -> dict:
    out = {"python": platform.python_version()}
    for dist in ("ood-bench", "mani-skill", "sapien", "torch", "numpy", "gymnasium", "ruckig"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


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

    def __init__(self, path: Path, fps: int = 3):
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


def first_frame(env, obs) -> np.ndarray:
    """The episode's first overhead frame: the observation's image, or rendered once when the env's
    observation has none (a state-only ``obs_mode``)."""
    if isinstance(obs, dict) and obs.get("sensor_data"):
        return env.overhead_rgb(obs)
    return np.asarray(env.render_rgb_array()[0].cpu())


def rollout(env, policy, episode: Episode, max_steps: int | None = None, video: Path | None = None,
            frame: Path | None = None) -> dict:
    """Run one episode (``max_steps`` control steps, by default the benchmark's horizon); returns its outcome
    fields (success, grasped, ..., steps, seconds, error). Writes the first overhead frame to ``frame``
    (a small JPEG) and the episode's video to ``video`` when given."""
    max_steps = protocol.horizon() if max_steps is None else max_steps
    start = time.perf_counter()
    outcome = dict(success=False, grasped=False, consecutive_grasp=False, lifted=False, n_lift_significant=0,
                   steps=0, error="")
    video = EpisodeVideo(video) if video else None
    try:
        obs, info = env.reset(options={"episode": episode.spec})
        info = _info_scalars(info)
        if frame:
            preview.save_thumbnail(frame, first_frame(env, obs))
        rgb = env.overhead_rgb(obs)
        if video:
            video.add(rgb, episode.prompt, 0, None)
        try:
            policy.reset(episode.prompt)
        except Exception as err:  # noqa: BLE001 - a failing policy fails its episode, not the run
            raise PolicyFailure(_one_line(err)) from err
        for step in range(max_steps):
            observation = dict(rgb=rgb, instruction=episode.prompt, step=step, state=env.privileged_state())
            try:
                action = check_action(policy.act(observation))
                terminate = bool(policy.should_terminate())
            except Exception as err:  # noqa: BLE001
                raise PolicyFailure(_one_line(err)) from err
            obs, _, _, _, info = env.step(action)
            info = _info_scalars(info)
            outcome["steps"] = step + 1
            rgb = env.overhead_rgb(obs)
            if video:
                video.add(rgb, episode.prompt, step + 1, info)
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


# --------------------------------------------------------------------------------------------------
# Worker state (one env and one policy per process)
# --------------------------------------------------------------------------------------------------
_WORKER: dict = {}


def _build(policy_name: str, checkpoint: str | None, overrides: dict):
    from .env import PickEnv
    from .policies import make_policy

    policy = make_policy(policy_name, checkpoint=checkpoint, **overrides)
    env = PickEnv()
    return env, policy


def _init_worker(policy_name, checkpoint, overrides):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _WORKER["args"] = (policy_name, checkpoint, overrides)
    _WORKER["env"], _WORKER["policy"] = _build(policy_name, checkpoint, overrides)


def _worker_rollout(episode: Episode, max_steps: int, video: Path | None, frame: Path):
    outcome = rollout(_WORKER["env"], _WORKER["policy"], episode, max_steps, video, frame)
    if outcome["error"].startswith("simulator:"):  # a broken scene: start the next episode from a new env
        _WORKER["env"].close()
        _WORKER["env"], _ = _build(*_WORKER["args"])
    return episode.id, outcome


# --------------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------------
@dataclass
class RunSummary:
    folder: Path
    total: int
    already_done: int
    ran: int
    successes: int
    errors: int
    seconds: float


def _render_backend() -> str:
    try:
        import sapien

        return f"sapien {sapien.__version__} render on {'cuda' if _cuda() else 'cpu (Vulkan: lavapipe or system driver)'}"
    except ImportError:
        return "unknown"


def _cuda() -> bool:
    try:
        import torch

        return bool(torch.cuda.is_available())
    except ImportError:
        return False


def run(config: RunConfig, log=print) -> RunSummary:
    from .policies import load_policy_config, make_policy

    if not config.episodes:
        raise RunError("the selection has no episodes")
    store = RunStore(config.folder)
    probe_policy = make_policy(config.policy, checkpoint=config.checkpoint, **config.policy_overrides) \
        if config.policy.startswith("remote://") else None
    policy_config = probe_policy.describe() if probe_policy else load_policy_config(config.policy)
    if probe_policy:
        probe_policy.close()
    if config.checkpoint:
        policy_config = {**policy_config, "checkpoint": config.checkpoint}
    run_id = config.folder.name
    meta = dict(run_id=run_id, policy=config.policy, suite=config.suite, selection=config.selection,
                episodes=[e.id for e in config.episodes], policy_config=policy_config, max_steps=config.max_steps,
                versions=software_versions(), created=datetime.now(timezone.utc).isoformat(timespec="seconds"))
    existing = store.open(meta, overwrite=config.overwrite)
    done = {r["episode_id"] for r in existing}
    pending = [e for e in config.episodes if e.id not in done]
    versions = meta["versions"]
    backend = _render_backend()
    successes = sum(bool(r.get("success")) for r in existing if r["episode_id"] in {e.id for e in config.episodes})
    errors = 0
    started = time.perf_counter()
    started_at = datetime.now(timezone.utc).isoformat(timespec="seconds")
    ran = 0

    def media(episode: Episode) -> tuple[Path | None, Path]:
        return (video_path(config.folder, episode.id) if config.video else None,
                frame_path(config.folder, episode.id))

    def record_of(episode: Episode, outcome: dict) -> dict:
        return dict(run_id=run_id, policy=config.policy, policy_config=policy_config, **episode.labels(),
                    **outcome, versions=versions, render_backend=backend, max_steps=config.max_steps,
                    finished_at=datetime.now(timezone.utc).isoformat(timespec="seconds"))

    preflight(pending)
    serial = config.workers <= 1 or len(pending) <= 1
    env = policy = None
    if serial and pending:  # build before the progress bar, so that a bad setting fails cleanly
        env, policy = _build(config.policy, config.checkpoint, config.policy_overrides)
    bar = _progress(len(config.episodes), len(config.episodes) - len(pending), config.progress)
    by_id = {e.id: e for e in pending}
    try:
        if serial:
            if pending:
                try:
                    for episode in pending:
                        outcome = rollout(env, policy, episode, config.max_steps, *media(episode))
                        store.append(record_of(episode, outcome))
                        ran += 1
                        successes += outcome["success"]
                        errors += bool(outcome["error"])
                        _advance(bar, successes, log, episode, outcome)
                        if outcome["error"].startswith("simulator:"):
                            env.close()
                            env, _ = _build(config.policy, config.checkpoint, config.policy_overrides)
                finally:
                    env.close()
                    policy.close()
        else:
            import multiprocessing

            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=config.workers, mp_context=ctx, initializer=_init_worker,
                                     initargs=(config.policy, config.checkpoint, config.policy_overrides)) as pool:
                futures = [pool.submit(_worker_rollout, e, config.max_steps, *media(e)) for e in pending]
                for future in as_completed(futures):
                    episode_id, outcome = future.result()
                    store.append(record_of(by_id[episode_id], outcome))
                    ran += 1
                    successes += outcome["success"]
                    errors += bool(outcome["error"])
                    _advance(bar, successes, log, by_id[episode_id], outcome)
    finally:
        if bar is not None:
            bar.close()
        store.finalize(order=[e.id for e in config.episodes])
        if pending:
            store.add_session(dict(started=started_at, seconds=round(time.perf_counter() - started, 1),
                                   episodes=ran, workers=config.workers))
    return RunSummary(config.folder, len(config.episodes), len(config.episodes) - len(pending), len(pending),
                      successes, errors, time.perf_counter() - started)


def preflight(episodes: list[Episode]) -> None:
    """Fail fast (one line naming the fix) if an asset the episodes need is missing from the cache."""
    from . import assets, objects, robot, scene

    if not episodes:
        return
    assets.raw_file(assets.SIMPLER_REPO, scene.OVERLAY_PATH)
    problems = assets.verify()  # checksums of every raw file (~0.2 s)
    if problems:
        raise assets.AssetError(f"{len(problems)} asset file(s) missing or corrupt (first: {problems[0]}); "
                                f"run: {assets.FIX_COMMAND}")
    for texture in {e.robot_texture for e in episodes}:
        assets.raw_file(assets.SIMPLER_REPO, robot.urdf_relative_path(texture))
    for object_id in {o for e in episodes for o in e.spec.object_ids}:
        objects.get(object_id).files()


def _progress(total: int, initial: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="episode", dynamic_ncols=True)


def _advance(bar, successes: int, log, episode: Episode, outcome: dict):
    if bar is None:
        return
    bar.update(1)
    bar.set_postfix_str(f"success {successes}/{bar.n}")
    if outcome["error"]:
        bar.write(f"{episode.id}: {outcome['error']}")
