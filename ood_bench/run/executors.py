"""What runs a run's episodes: one env and one policy, in this process, in worker processes or in Ray actors.

``WorkerSpec`` says what a worker builds (the policy by name, the env at the policy's protocol, observing
only what the policy looks at) and where an episode's media go (its first frame, its video with ``video``), and
is sent to every worker; ``EpisodeWorker`` holds what it built and rolls out one episode at a time. A simulator
failure is recorded with its episode and the next episode starts from a new env, so a broken scene fails one
episode, not the run. ``SerialExecutor`` and ``ProcessExecutor`` run the episodes here (``ray_actors.py``:
on Ray actors); each yields (episode id, outcome) as episodes finish and says how many envs run at once
(``parallel``).
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from ..benchmark.protocol import Protocol
from ..benchmark.records import frame_path, video_path
from ..benchmark.suites import Episode
from .rollout import make_env, rollout


@dataclass(frozen=True)
class WorkerSpec:
    policy: str  # a policy name or remote://HOST:PORT
    protocol: Protocol  # the run's, horizon included: it sets the env's frequencies and the episode's length
    obs_mode: str
    checkpoint: str | None = None
    overrides: dict = field(default_factory=dict)
    run_folder: Path | None = None  # where each episode's first frame (and video) go; None: nowhere
    video: bool = False
    policy_config: dict | None = None  # the run's resolved config: workers build exactly it (any machine)

    def build_env(self):
        return make_env(self.protocol, self.obs_mode)

    def build_policy(self):
        from ..policies import make_policy
        from ..policies.registry import build_policy

        if self.policy_config is not None:
            return build_policy(self.policy_config)
        return make_policy(self.policy, checkpoint=self.checkpoint, **self.overrides)

    def media(self, episode: Episode) -> tuple[Path | None, Path | None]:
        """(video, first frame) paths of an episode."""
        if self.run_folder is None:
            return None, None
        return (video_path(self.run_folder, episode.id) if self.video else None,
                frame_path(self.run_folder, episode.id))


class EpisodeWorker:
    """One env and one policy built from a ``WorkerSpec``; ``run(episode)`` gives the episode's outcome."""

    def __init__(self, spec: WorkerSpec, single_thread: bool = False) -> None:
        if single_thread:  # one worker a core: no oversubscription by OpenMP inside the simulator's stack
            os.environ.setdefault("OMP_NUM_THREADS", "1")
        self.spec = spec
        self.policy = spec.build_policy()  # first: a bad policy setting fails before the env is built
        try:
            self.env = spec.build_env()
        except BaseException:
            self.policy.close()
            raise

    def run(self, episode: Episode) -> tuple[str, dict]:
        outcome = rollout(self.env, self.policy, episode, self.spec.protocol.max_episode_steps,
                          *self.spec.media(episode))
        if outcome["error"].startswith("simulator:"):  # a broken scene: start the next episode from a new env
            self.env.close()
            self.env = self.spec.build_env()
        return episode.id, outcome

    def close(self) -> None:
        try:
            self.env.close()
        finally:
            self.policy.close()


class SerialExecutor:
    """The episodes one after another in this process."""

    parallel = 1

    def __init__(self, spec: WorkerSpec) -> None:
        self.worker = EpisodeWorker(spec)

    def results(self, episodes: Iterable[Episode]) -> Iterator[tuple[str, dict]]:
        for episode in episodes:
            yield self.worker.run(episode)

    def close(self) -> None:
        self.worker.close()


class ProcessExecutor:
    """The episodes spread over ``workers`` processes of this machine, each with its own env and policy."""

    def __init__(self, spec: WorkerSpec, workers: int) -> None:
        self.parallel = workers
        self.pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_init_process_worker, initargs=(spec,))

    def results(self, episodes: Iterable[Episode]) -> Iterator[tuple[str, dict]]:
        futures = [self.pool.submit(_run_in_process_worker, e) for e in episodes]
        for future in as_completed(futures):
            yield future.result()

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)


# One worker per process of a ``ProcessPoolExecutor`` (its initializer builds it).
_PROCESS_WORKER: list[EpisodeWorker] = []


def exit_with_parent() -> None:
    """End this worker process as soon as the process that started it is gone (killed, not only stopped
    cleanly): otherwise its blocking wait for the next episode keeps it, and its env, alive."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch():
        parent.join()
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _init_process_worker(spec: WorkerSpec) -> None:
    exit_with_parent()
    _PROCESS_WORKER[:] = [EpisodeWorker(spec, single_thread=True)]


def _run_in_process_worker(episode: Episode) -> tuple[str, dict]:
    return _PROCESS_WORKER[0].run(episode)
