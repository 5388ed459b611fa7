"""Rollouts: run a policy on a suite's episodes and record one result per episode, resumably, in parallel.

The policy's protocol (the benchmark's, ``scenes/suites.yaml``, with the deviations its ``policies/<name>.yaml``
states; for ``remote://`` the served policy's) sets the env's physics and control frequency and the episode
length (SIMPLER's TimeLimit); run.json and every record carry it. Each episode runs for its protocol's steps
or until the policy predicts termination; its record holds SIMPLER's value of ``success`` at the last step,
whether the target was ever grasped (and ever grasped for 5 consecutive steps), whether it was lifted at the
last step, and the count of significantly-lifted steps. A policy that raises, returns NaN or a wrong-shaped
action fails that episode with the reason recorded; the run goes on. One that breaks its interface (a
SimplerEnv-style action dict without ``world_vector``, ...: ``PolicyContractError``) stops the run with one line,
and that episode is not recorded.

The policy is a named one (``policies/<name>.yaml``), a class of the user's (``FILE.py:Class``, ``module:Class``:
named ``policy_name``, else by the class) or ``remote://``. A class's ``source`` (its file and sha256) is part of
the run's identity: a run resumes only with the same code.

The env renders only what is looked at: a policy that reads no image (the scripted oracle) gets a physics-only
env unless a video is recorded or ``render`` is asked for; the record's ``obs_mode`` says which ran, and the
outcomes are the same either way. The episodes run one after another here, in worker processes
(``executors``), or in Ray actors across machines (``executor="ray"``, ``ray_actors.py``), with the same records.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import re
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

from ..benchmark import paths, protocol
from ..benchmark.protocol import Protocol
from ..benchmark.records import RunError, RunStore
from ..benchmark.suites import Episode
from ..policies.user_class import source_label
from .executors import ProcessExecutor, SerialExecutor, WorkerSpec
from .rollout import IMAGE_OBS_MODE, obs_mode_for


@dataclass
class RunConfig:
    policy: str
    suite: str
    episodes: list[Episode]
    results_root: Path = field(default_factory=paths.results_root)
    run_name: str | None = None
    selection: dict = field(default_factory=dict)  # the filters that chose ``episodes`` (part of the run's identity)
    # parallel envs (processes, or Ray actors); None: 1, or the Ray cluster's CPUs; AUTO_WORKERS (what `ood-bench run`
    # gives without --workers): ``default_workers`` processes, or the Ray cluster's CPUs
    workers: int | None = None
    executor: str = "process"  # "process" (this machine) or "ray" (``ray_options``)
    ray_options: Any = None  # ray_actors.RayOptions
    video: bool = False
    render: bool = False  # render the image at every step even if the policy reads none
    overwrite: bool = False
    checkpoint: str | None = None
    policy_overrides: dict = field(default_factory=dict)
    max_steps: int | None = None  # replaces the protocol's max_episode_steps
    progress: bool = True
    policy_name: str | None = None  # the name of a policy class's runs (--name; default: the class's own)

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
    """The run's policy: its config here (overrides applied), or what the server at ``remote://`` serves.

    Its protocol is resolved here, once: the policy's (the benchmark's with its YAML's deviations, or the served
    policy's), with ``max_steps`` as its horizon. A policy built here gets that horizon in its config's
    ``protocol`` (the scripted oracle plans with it); a served one keeps its server's config.
    """
    from ..policies import PolicyError, make_policy
    from ..policies.registry import REMOTE_PREFIX, adapter_class, resolve_config

    horizon = None if config.max_steps is None else {"max_episode_steps": int(config.max_steps)}
    if not config.policy.startswith(REMOTE_PREFIX):  # a named policy, or a class of the user's (FILE.py:Class)
        overrides = dict(config.policy_overrides)
        if horizon:
            overrides["protocol"] = {**(overrides.get("protocol") or {}), **horizon}
        policy_config = resolve_config(config.policy, config.checkpoint, overrides, config.policy_name)
        return RunPolicy(str(policy_config["name"]), str(policy_config["display_name"]), policy_config,
                         protocol.resolve(policy_config["protocol"]),
                         needs_image=bool(adapter_class(policy_config["adapter"]).needs_image))
    with make_policy(config.policy, checkpoint=config.checkpoint, policy_name=config.policy_name,
                     **config.policy_overrides) as probe:
        description = probe.describe()
    name, served_config = description.get("name"), description.get("config")
    if not isinstance(name, str) or not name or name.startswith(REMOTE_PREFIX) or not isinstance(served_config, dict) \
            or description.get("protocol") is None:
        raise PolicyError(f"the server at {config.policy} does not say which policy it serves, or its protocol; "
                          f"a server must run the same ood-bench version as the client")
    return RunPolicy(name, str(description.get("display_name") or name), served_config,
                     protocol.resolve(description["protocol"], horizon, source=f"policy {name!r} protocol"),
                     needs_image=bool(description.get("needs_image", True)), address=config.policy,
                     description=description)


def run(config: RunConfig, log=print) -> RunSummary:
    if not config.episodes:
        raise RunError("the selection has no episodes")
    policy = resolve_policy(config)
    obs_mode = IMAGE_OBS_MODE if config.render else obs_mode_for(policy.needs_image, config.video)
    folder = config.folder(policy.name)
    store = RunStore(folder)
    records = _Records(folder.name, policy, obs_mode)
    existing = store.open(records.run_meta(config), overwrite=config.overwrite,
                          identity_keys=("policy", "policy_source", "suite", "selection", "protocol"))
    done = {r["episode_id"] for r in existing}
    pending = [e for e in config.episodes if e.id not in done]
    wanted = {e.id for e in config.episodes}
    tally = dict(ran=0, errors=0, successes=sum(bool(r.get("success")) for r in existing if r["episode_id"] in wanted))
    started, started_at = time.perf_counter(), _now()
    preflight(pending)
    spec = worker_spec(config, policy, obs_mode, folder)
    # workers are built before the progress bar, so that a bad setting fails cleanly
    executor = _executor(config, spec, len(pending), policy) if pending else None
    bar = _progress(len(config.episodes), len(config.episodes) - len(pending), config.progress)
    progress = dict(started=time.perf_counter(), remaining=len(pending))
    by_id = {e.id: e for e in pending}
    try:
        for episode_id, outcome in executor.results(pending) if executor is not None else ():
            store.append(records.record(by_id[episode_id], outcome))
            tally["ran"] += 1
            tally["successes"] += outcome["success"]
            tally["errors"] += bool(outcome["error"])
            progress["remaining"] -= 1
            _advance(bar, tally, progress, by_id[episode_id], outcome)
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
                                       episodes=tally["ran"], workers=executor.parallel, executor=config.executor,
                                       obs_mode=obs_mode))
    return RunSummary(folder, len(config.episodes), len(config.episodes) - len(pending), len(pending),
                      tally["successes"], tally["errors"], time.perf_counter() - started)


def worker_spec(config: RunConfig, policy: RunPolicy, obs_mode: str, folder: Path | None = None) -> WorkerSpec:
    """What each worker builds: the env at the run's protocol and the policy from the run's resolved config (a
    served one by its address)."""
    return WorkerSpec(config.policy, policy.protocol, obs_mode, config.checkpoint, dict(config.policy_overrides),
                      run_folder=folder.resolve() if folder else None, video=config.video,
                      policy_config=None if policy.address else policy.config)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class _Records:
    """What a run writes: its run.json and, per episode, the record of the outcome with its labels."""

    def __init__(self, run_id: str, policy: RunPolicy, obs_mode: str) -> None:
        self.run_id, self.policy, self.obs_mode = run_id, policy, obs_mode
        self.about_policy = dict(policy=policy.name, policy_display_name=policy.display_name,
                                 policy_address=policy.address, policy_config=policy.config)
        self.versions = software_versions()
        self.backend = _render_backend()

    def run_meta(self, config: RunConfig) -> dict[str, Any]:
        protocol = self.policy.protocol
        return dict(run_id=self.run_id, **self.about_policy, policy_description=self.policy.description,
                    policy_source=source_label(self.policy.config.get("source")), suite=config.suite, selection=config.selection, episodes=[e.id for e in config.episodes],
                    protocol=protocol.as_dict(), max_steps=protocol.max_episode_steps, versions=self.versions,
                    created=_now())

    def record(self, episode: Episode, outcome: dict) -> dict[str, Any]:
        protocol = self.policy.protocol
        return dict(run_id=self.run_id, **self.about_policy, **episode.labels(), **outcome, versions=self.versions,
                    render_backend=self.backend, obs_mode=self.obs_mode, sim_freq=protocol.sim_freq,
                    control_freq=protocol.control_freq, max_steps=protocol.max_episode_steps, finished_at=_now())


AUTO_WORKERS = 0


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def default_workers(cores: int, pending: int, light_policy: bool) -> int:
    """Worker processes when ``--workers`` is not given: one env per core, no more than there are episodes, for a
    policy that costs a worker nothing but its env (one that reads no image, the scripted oracle, or one served
    elsewhere); one for a model built in process, which every worker would load again. No core is left for the
    driver: it only writes records, and on 2 cores 2 workers finish the OOD suite sooner than 1 (performance.md)."""
    return max(1, min(cores, pending)) if light_policy else 1


def _executor(config: RunConfig, spec: WorkerSpec, pending: int, policy: RunPolicy):
    if config.executor == "ray":
        from .ray_actors import RayExecutor

        return RayExecutor(spec, config.ray_options, workers=config.workers or None, pending=pending)
    if config.executor != "process":
        raise RunError(f"unknown executor {config.executor!r}; known: process, ray")
    if config.workers == AUTO_WORKERS:
        light = policy.address is not None or not policy.needs_image
        workers = default_workers(usable_cores(), pending, light)
    else:
        workers = min(config.workers or 1, pending)
    return SerialExecutor(spec) if workers <= 1 else ProcessExecutor(spec, workers)


def preflight(episodes: list[Episode]) -> None:
    """Fail fast (one line naming the fix) if an asset the episodes need is missing from the cache: the env's
    own (its registration declares them) and the episodes' objects."""
    from ..benchmark import assets
    from ..sim.registration import ENV_ASSET_GROUPS

    if episodes:
        assets.check(ENV_ASSET_GROUPS, {o for e in episodes for o in e.spec.object_ids})


def _progress(total: int, initial: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    # the rate and the time left are this session's (progress_text), not tqdm's per-second ones
    return tqdm(total=total, initial=initial, unit="episode", dynamic_ncols=True,
                bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}{postfix}]")


def format_duration(seconds: float) -> str:
    """``1:02:03``, ``4:05`` or ``0:07``."""
    seconds = max(0, round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


def progress_text(successes: int, done: int, ran: int, elapsed_s: float, remaining: int) -> str:
    """The progress bar's postfix: successes of the episodes done, this session's episodes per minute (``ran`` in
    ``elapsed_s``, start-up included) and the time left at that rate for the ``remaining`` episodes."""
    text = f"success {successes}/{done}"
    if ran > 0 and elapsed_s > 0:
        per_minute = 60.0 * ran / elapsed_s
        text += f", {per_minute:.1f} episodes/min, {format_duration(60.0 * remaining / per_minute)} left"
    return text


def _advance(bar, tally: dict, progress: dict, episode: Episode, outcome: dict):
    if bar is None:
        return
    # the postfix first, so that the one redraw of update shows the count and the text together
    bar.set_postfix_str(progress_text(tally["successes"], bar.n + 1, tally["ran"],
                                      time.perf_counter() - progress["started"], progress["remaining"]), refresh=False)
    bar.update(1)
    if outcome["error"]:
        bar.write(f"{episode.id}: {outcome['error']}")
