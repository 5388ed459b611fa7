"""What runs a run's episodes: one env and one policy, in this process, in worker processes or in Ray actors.

``WorkerSpec`` says what a worker builds (the policy by name, the env at the policy's protocol, observing
only what the policy looks at) and is sent to every worker; ``EpisodeWorker`` holds what it built and rolls out
one episode at a time. A simulator failure is recorded with its episode and the next episode starts from a new
env, so a broken scene fails one episode, not the run.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from .protocol import Protocol
from .rollout import make_env, rollout
from .suites import Episode


@dataclass(frozen=True)
class WorkerSpec:
    policy: str  # a policy name or remote://HOST:PORT
    protocol: Protocol
    obs_mode: str
    max_steps: int
    checkpoint: str | None = None
    overrides: dict = field(default_factory=dict)
    video_dir: Path | None = None
    policy_config: dict | None = None  # the run's resolved config: workers build exactly it (any machine)

    def build_env(self):
        return make_env(self.protocol, self.obs_mode)

    def build_policy(self):
        from .policies import make_policy
        from .policies.registry import build_policy

        if self.policy_config is not None:
            return build_policy(self.policy_config)
        return make_policy(self.policy, checkpoint=self.checkpoint, **self.overrides)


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
        outcome = rollout(self.env, self.policy, episode, self.spec.max_steps, self.spec.video_dir)
        if outcome["error"].startswith("simulator:"):  # a broken scene: start the next episode from a new env
            self.env.close()
            self.env = self.spec.build_env()
        return episode.id, outcome

    def close(self) -> None:
        try:
            self.env.close()
        finally:
            self.policy.close()


# One worker per process of a ``ProcessPoolExecutor`` (its initializer builds it).
_PROCESS_WORKER: list[EpisodeWorker] = []


def init_process_worker(spec: WorkerSpec) -> None:
    _PROCESS_WORKER[:] = [EpisodeWorker(spec, single_thread=True)]


def run_in_process_worker(episode: Episode) -> tuple[str, dict]:
    return _PROCESS_WORKER[0].run(episode)
