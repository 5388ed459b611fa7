"""Episodes as Ray actors, on one machine or many: ``ood-bench run --executor ray [--ray-address ADDR]``.

Each env actor (``RayEnvActor``, ``cpus_per_env`` CPUs) holds one env and one policy, exactly as a ``--workers``
process does (``workers.EpisodeWorker``), and runs one episode at a time; this process, the driver, keeps one
episode in flight per actor and writes every record as its result comes back, so the records, the resume rule
(episodes already recorded are skipped) and the failure isolation (a policy or simulator error fails its
episode, recorded) are those of a local run. An actor that dies (its node lost, a crash) is replaced and its
episode run again once on the new actor; if that one dies too the episode is recorded as failed. An episode's
first frame and video are written on the actor's node and sent back into the run folder.

The policy is either built by every env actor, or, with ``serve_policy``, built once in a policy actor with
``policy_gpus`` GPUs that serves every env actor over the policy protocol (``ood-bench serve`` inside the actor,
on the node's address with a random token, batching the env actors' concurrent requests: ``max_batch``, by
default the number of env actors).
"""

from __future__ import annotations

import os
import secrets
import shutil
import tempfile
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

from ..benchmark.records import RunError
from ..benchmark.suites import Episode
from ..policies.base import PolicyContractError
from ..policies.batching import DEFAULT_MAX_WAIT_MS
from .executors import EpisodeWorker, WorkerSpec
from .rollout import failed_outcome

RAY_FIX = "install it with: pip install 'ood-bench[ray]'"
LOCAL_OBJECT_STORE_BYTES = 256 * 2**20  # episodes send back records, a small JPEG and a video at most


@dataclass(frozen=True)
class RayOptions:
    address: str | None = None  # None: start a local Ray instance with this machine's CPUs
    cpus_per_env: float = 1.0
    serve_policy: bool = False
    policy_gpus: float = 1.0
    policy_cpus: float = 1.0
    max_batch: int | None = None  # None: the number of env actors
    max_wait_ms: float = DEFAULT_MAX_WAIT_MS


class RayEnvActor(EpisodeWorker):
    """An ``EpisodeWorker`` in a Ray actor: its episodes' first frames and videos are written on its node, in a
    folder of its own, and go back to the driver as bytes."""

    def __init__(self, spec: WorkerSpec) -> None:
        self._media_folder = Path(tempfile.mkdtemp(prefix="ood-bench-media-")) if spec.run_folder else None
        super().__init__(replace(spec, run_folder=self._media_folder), single_thread=True)

    def ready(self) -> bool:
        return True

    def run_episode(self, episode: Episode) -> tuple[str, dict, dict[str, bytes]]:
        """(episode id, outcome, {"video" / "frame": the file's bytes, for those written})."""
        episode_id, outcome = self.run(episode)
        media = {}
        for kind, path in zip(("video", "frame"), self.spec.media(episode)):
            if path is not None and path.exists():
                media[kind] = path.read_bytes()
                path.unlink()
        return episode_id, outcome, media

    def close(self) -> None:
        try:
            super().close()
        finally:
            if self._media_folder is not None:
                shutil.rmtree(self._media_folder, ignore_errors=True)


def _write_atomically(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _with_token(spec: WorkerSpec) -> WorkerSpec:
    """A served policy's spec with this process's token (``$OOD_BENCH_TOKEN``) as an explicit setting: env actors
    on other nodes do not have this process's environment."""
    from ..policies.registry import REMOTE_PREFIX
    from ..policies.serving.client import TOKEN_ENV

    token = os.environ.get(TOKEN_ENV)
    if not spec.policy.startswith(REMOTE_PREFIX) or not token or "token" in spec.overrides:
        return spec
    return replace(spec, overrides={**spec.overrides, "token": token})


def _import_ray():
    try:
        import ray
    except ImportError:
        raise RunError(f"--executor ray needs Ray: {RAY_FIX}") from None
    return ray


def _one_line(exc: BaseException, limit: int = 400) -> str:
    return " ".join(str(exc).split())[:limit]


class RayExecutor:
    """Runs a run's pending episodes on Ray actors; ``results`` yields (episode id, outcome) as they finish."""

    def __init__(self, spec: WorkerSpec, options: RayOptions | None, workers: int | None, pending: int) -> None:
        self.ray = ray = _import_ray()
        self.options = options = options or RayOptions()
        self.spec = spec
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        try:
            if options.address:
                ray.init(address=options.address, log_to_driver=False, logging_level="WARNING")
            else:
                ray.init(object_store_memory=LOCAL_OBJECT_STORE_BYTES, include_dashboard=False, log_to_driver=False,
                         logging_level="WARNING")
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise RunError(f"cannot start or join Ray{f' at {options.address}' if options.address else ''}: "
                           f"{_one_line(exc)}") from None
        self.policy_actor = None
        self.actors: list = []
        try:
            cpus = float(ray.cluster_resources().get("CPU", 0))
            free = cpus - (options.policy_cpus if options.serve_policy else 0.0)
            if workers and workers * options.cpus_per_env > free:  # the actors would wait for CPUs forever
                raise RunError(f"--workers {workers} with --cpus-per-env {options.cpus_per_env:g} needs "
                               f"{workers * options.cpus_per_env:g} CPUs; the Ray cluster has {free:g} for env actors")
            count = workers or max(1, int(free // options.cpus_per_env))
            count = max(1, min(count, pending))
            self.parallel = count
            self.env_spec = self._serve_policy(spec, count) if options.serve_policy else _with_token(spec)
            self.actor_class = ray.remote(num_cpus=options.cpus_per_env)(RayEnvActor)
            self.actors = [self._start_actor() for _ in range(count)]
            self._get([actor.ready.remote() for actor in self.actors], "the env actors")
        except BaseException:
            self.close()
            raise

    # -- set-up ------------------------------------------------------------------------------------

    def _serve_policy(self, spec: WorkerSpec, env_actors: int) -> WorkerSpec:
        """Start the policy actor; the env actors' spec then names it as remote://NODE:PORT with its token."""
        from ..policies.serving.server import ServingActor

        options = self.options
        if spec.policy_config is None:
            raise RunError(f"--serve-policy serves a named policy; {spec.policy} is served already")
        token = secrets.token_urlsafe(24)
        actor_class = self.ray.remote(num_cpus=options.policy_cpus, num_gpus=options.policy_gpus)(ServingActor)
        self.policy_actor = actor_class.remote(spec.policy_config, token, options.max_batch or env_actors,
                                               options.max_wait_ms)
        uri = self._get(self.policy_actor.uri.remote(), "the policy actor")
        return replace(spec, policy=uri, checkpoint=None, overrides={"token": token}, policy_config=None)

    def _start_actor(self):
        return self.actor_class.remote(self.env_spec)

    def _get(self, ref, what: str):
        try:
            return self.ray.get(ref)
        except self.ray.exceptions.RayError as exc:
            raise RunError(f"{what} could not start: {_one_line(exc)}") from None

    # -- the run -----------------------------------------------------------------------------------

    def results(self, episodes: Iterable[Episode]) -> Iterator[tuple[str, dict]]:
        ray = self.ray
        queue = deque(episodes)
        in_flight: dict = {}  # result ref -> (actor, episode, attempt)

        def submit(actor, episode: Episode, attempt: int = 0) -> None:
            in_flight[actor.run_episode.remote(episode)] = (actor, episode, attempt)

        for actor in self.actors:
            if queue:
                submit(actor, queue.popleft())
        while in_flight:
            (ref,), _ = ray.wait(list(in_flight), num_returns=1)
            actor, episode, attempt = in_flight.pop(ref)
            try:
                episode_id, outcome, media = ray.get(ref)
            except ray.exceptions.RayActorError as exc:  # the actor is gone: replace it
                self.actors.remove(actor)
                actor = self._start_actor()
                self.actors.append(actor)
                if attempt == 0:
                    submit(actor, episode, attempt=1)  # once more, on the new actor
                    continue
                episode_id, media = episode.id, {}
                outcome = failed_outcome(f"simulator: the Ray actor running it died twice ({_one_line(exc, 200)})")
            except ray.exceptions.RayTaskError as exc:  # the worker itself failed (rebuilding its env)
                if isinstance(exc.cause, PolicyContractError):  # the policy broke its interface: the run stops
                    raise exc.cause from None
                self.actors.remove(actor)
                ray.kill(actor)
                actor = self._start_actor()
                self.actors.append(actor)
                episode_id, media = episode.id, {}
                outcome = failed_outcome(f"simulator: {_one_line(exc, 300)}")
            for kind, path in zip(("video", "frame"), self.spec.media(episode)):
                if path is not None and kind in media:
                    _write_atomically(path, media[kind])
            if queue:
                submit(actor, queue.popleft())
            yield episode_id, outcome

    def close(self) -> None:
        ray = self.ray
        for actor in self.actors + ([self.policy_actor] if self.policy_actor is not None else []):
            try:
                ray.kill(actor)
            except Exception:  # noqa: BLE001 - already gone
                pass
        self.actors, self.policy_actor = [], None
        ray.shutdown()
