"""Rollouts: run a policy on a suite's episodes and record one result per episode, resumably, in parallel.

The policy's protocol (the benchmark's, ``scenes/suites.yaml``, with the deviations its ``policies/<name>.yaml``
states; for ``remote://`` the served policy's) sets the env's physics and control frequency and the episode
length (SIMPLER's TimeLimit); run.json and every record carry it. Each episode runs for its protocol's steps
or until the policy predicts termination; its record holds SIMPLER's value of ``success`` at the last step,
whether the target was ever grasped (and ever grasped for 5 consecutive steps), whether it was lifted at the
last step, and the count of significantly-lifted steps. A policy that raises, returns NaN or a wrong-shaped
action fails that episode with the reason recorded; the run goes on.

The env renders only what is looked at: a policy that reads no image (the scripted oracle) gets a physics-only
env unless a video is recorded or ``render`` is asked for; the record's ``obs_mode`` says which ran, and the
outcomes are the same either way. The episodes run one after another here, in worker processes
(``workers``), or in Ray actors across machines (``executor="ray"``, ``ray_executor.py``), with the same records.
"""

from __future__ import annotations

import hashlib
import json
import platform
import re
import time
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

from . import paths
from .protocol import Protocol
from .records import RunError, RunStore
from .rollout import IMAGE_OBS_MODE, obs_mode_for
from .suites import Episode
from .workers import ProcessExecutor, SerialExecutor, WorkerSpec


@dataclass
class RunConfig:
    policy: str
    suite: str
    episodes: list[Episode]
    results_root: Path = field(default_factory=paths.results_root)
    run_name: str | None = None
    selection: dict = field(default_factory=dict)  # the filters that chose ``episodes`` (part of the run's identity)
    workers: int | None = None  # parallel envs (processes, or Ray actors); None: 1, or the Ray cluster's CPUs
    executor: str = "process"  # "process" (this machine) or "ray" (``ray_options``)
    ray_options: Any = None  # ray_executor.RayOptions
    video: bool = False
    render: bool = False  # render the image at every step even if the policy reads none
    overwrite: bool = False
    checkpoint: str | None = None
    policy_overrides: dict = field(default_factory=dict)
    max_steps: int | None = None  # replaces the protocol's max_episode_steps
    progress: bool = True

    def folder(self, policy_name: str) -> Path:
        """The run's folder: ``run_name``, else named after the policy (the served one for ``remote://``)."""
        return self.results_root / (self.run_name or default_run_name(policy_name, self.suite, self.selection))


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


@dataclass(frozen=True)
class RunPolicy:
    """What a run records of its policy, the same whether it is built here or served (``remote://``).

    ``name``, ``display_name`` and ``config`` are the policy's own (for ``remote://``, the served policy's:
    its records and table rows are that policy's, matched to the paper's row by name, and two policies
    served from one address stay apart); ``address`` is where it was served from (None when built here) and
    ``description`` what the server said of it (class, checkpoint source, resize backend, ...).
    """

    name: str
    display_name: str
    config: dict
    protocol: Protocol
    needs_image: bool = True
    address: str | None = None
    description: dict | None = None


def resolve_policy(config: RunConfig) -> RunPolicy:
    """The run's policy: its config here (overrides applied), or what the server at ``remote://`` serves."""
    from .policies import PolicyError, load_policy_config, make_policy
    from .policies.registry import REMOTE_PREFIX, adapter_class, apply_overrides

    if not config.policy.startswith(REMOTE_PREFIX):
        policy_config = apply_overrides(load_policy_config(config.policy), config.checkpoint, **config.policy_overrides)
        return RunPolicy(config.policy, str(policy_config["display_name"]), policy_config,
                         policy_protocol(policy_config, config.max_steps),
                         needs_image=bool(adapter_class(policy_config["adapter"]).needs_image))
    with make_policy(config.policy, checkpoint=config.checkpoint, **config.policy_overrides) as probe:
        description = probe.describe()
    name, served_config = description.get("name"), description.get("config")
    if not isinstance(name, str) or not name or name.startswith(REMOTE_PREFIX) or not isinstance(served_config, dict):
        raise PolicyError(f"the server at {config.policy} does not say which policy it serves; "
                          f"a server must run the same ood-bench version as the client")
    return RunPolicy(name, str(description.get("display_name") or name), served_config,
                     policy_protocol(description, config.max_steps), needs_image=bool(description.get("needs_image", True)),
                     address=config.policy, description=description)


def policy_protocol(description: dict, max_steps: int | None = None) -> Protocol:
    """The protocol a policy's description or config states, with ``max_steps`` replacing its episode length."""
    from .policies.base import PolicyError

    value = description.get("protocol")
    if value is None:
        raise PolicyError(f"policy {description.get('name')!r} states no protocol (sim_freq, control_freq, "
                          f"max_episode_steps); a server must run the same ood-bench version as the client")
    protocol = Protocol.from_mapping(value, source=f"policy {description.get('name')!r} protocol")
    return protocol if max_steps is None else replace(protocol, max_episode_steps=int(max_steps))


def run(config: RunConfig, log=print) -> RunSummary:
    if not config.episodes:
        raise RunError("the selection has no episodes")
    policy_of_run = resolve_policy(config)
    protocol = policy_of_run.protocol
    max_steps = protocol.max_episode_steps
    obs_mode = IMAGE_OBS_MODE if config.render else obs_mode_for(policy_of_run.needs_image, config.video)
    folder = config.folder(policy_of_run.name)
    store = RunStore(folder)
    run_id = folder.name
    about_policy = dict(policy=policy_of_run.name, policy_display_name=policy_of_run.display_name,
                        policy_address=policy_of_run.address, policy_config=policy_of_run.config)
    meta = dict(run_id=run_id, **about_policy, policy_description=policy_of_run.description, suite=config.suite,
                selection=config.selection, episodes=[e.id for e in config.episodes], protocol=protocol.as_dict(),
                max_steps=max_steps, versions=software_versions(),
                created=datetime.now(timezone.utc).isoformat(timespec="seconds"))
    existing = store.open(meta, identity_keys=("policy", "suite", "selection", "protocol"), overwrite=config.overwrite)
    done = {r["episode_id"] for r in existing}
    pending = [e for e in config.episodes if e.id not in done]
    versions = meta["versions"]
    backend = _render_backend()
    successes = sum(bool(r.get("success")) for r in existing if r["episode_id"] in {e.id for e in config.episodes})
    errors = 0
    started = time.perf_counter()
    started_at = datetime.now(timezone.utc).isoformat(timespec="seconds")
    ran = 0

    def record_of(episode: Episode, outcome: dict) -> dict[str, Any]:
        return dict(run_id=run_id, **about_policy, **episode.labels(),
                    **outcome, versions=versions, render_backend=backend, obs_mode=obs_mode,
                    sim_freq=protocol.sim_freq, control_freq=protocol.control_freq, max_steps=max_steps,
                    finished_at=datetime.now(timezone.utc).isoformat(timespec="seconds"))

    preflight(pending)
    spec = WorkerSpec(config.policy, protocol, obs_mode, max_steps, config.checkpoint, dict(config.policy_overrides),
                      run_folder=folder.resolve(), video=config.video,
                      policy_config=None if policy_of_run.address else policy_of_run.config)
    # workers are built before the progress bar, so that a bad setting fails cleanly
    executor = _executor(config, spec, len(pending)) if pending else None
    bar = _progress(len(config.episodes), len(config.episodes) - len(pending), config.progress)
    by_id = {e.id: e for e in pending}
    try:
        if executor is not None:
            for episode_id, outcome in executor.results(pending):
                store.append(record_of(by_id[episode_id], outcome))
                ran += 1
                successes += outcome["success"]
                errors += bool(outcome["error"])
                _advance(bar, successes, log, by_id[episode_id], outcome)
    finally:
        try:
            if executor is not None:
                executor.close()
        finally:
            if bar is not None:
                bar.close()
            store.finalize(order=[e.id for e in config.episodes])
            if executor is not None:
                store.add_session(dict(started=started_at, seconds=round(time.perf_counter() - started, 1),
                                       episodes=ran, workers=executor.parallel, executor=config.executor,
                                       obs_mode=obs_mode))
    return RunSummary(folder, len(config.episodes), len(config.episodes) - len(pending), len(pending),
                      successes, errors, time.perf_counter() - started)


def _executor(config: RunConfig, spec: WorkerSpec, pending: int):
    if config.executor == "ray":
        from .ray_executor import RayExecutor

        return RayExecutor(spec, config.ray_options, workers=config.workers, pending=pending)
    if config.executor != "process":
        raise RunError(f"unknown executor {config.executor!r}; known: process, ray")
    workers = min(config.workers or 1, pending)
    return SerialExecutor(spec) if workers <= 1 else ProcessExecutor(spec, workers)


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
