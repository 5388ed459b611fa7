"""Batched inference across episode streams: one forward pass for the concurrent requests of many forks.

A policy that batches (the learned adapters, ``can_batch``) splits ``act`` into three phases:

    request = policy.prepare(observation)    per-episode work before the model, on the episode's own fork
                                             (resize, frame history, PRNG key, policy state in)
    outputs = policy.infer_batch(requests)   one forward pass of the model all forks share, for the requests
                                             of any of its forks, in order
    action  = policy.finish(output)          per-episode work after the model, on the episode's fork
                                             (ensembling, gripper, policy state out)

and its ``act`` runs the same phases with the framework's one-sample call (``infer``), so an action is the same
whether it was computed alone or in a batch, within float tolerance (the tests check it on the tiny models).

``Batcher`` is the server's side: requests submitted from many threads (one per connection) are gathered into
one ``infer_batch`` call of at most ``max_batch`` requests, waiting at most ``max_wait_s`` after the first one
for more, and not at all once every open episode stream has a request in. A batch that raises is retried one
request at a time, so a bad request fails alone.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence
from typing import Any

from .base import PolicyError

DEFAULT_MAX_WAIT_MS = 20.0  # a fraction of a 7B model's forward pass; spreads of a few ms between clients still batch


class _Pending:
    __slots__ = ("request", "done", "output", "error")

    def __init__(self, request: Any) -> None:
        self.request = request
        self.done = threading.Event()
        self.output: Any = None
        self.error: BaseException | None = None


class Batcher:
    """Runs ``infer_batch`` on the requests that ``submit`` receives, gathered into batches, in one thread."""

    def __init__(self, infer_batch: Callable[[list], Sequence], max_batch: int, max_wait_s: float,
                 streams: Callable[[], int] = lambda: 1) -> None:
        if max_batch < 1 or max_wait_s < 0:
            raise PolicyError(f"max_batch must be >= 1 and max_wait >= 0, got {max_batch} and {max_wait_s}")
        self._infer_batch = infer_batch
        self.max_batch = int(max_batch)
        self.max_wait_s = float(max_wait_s)
        self._streams = streams  # how many requests could come at most (the open connections)
        self._condition = threading.Condition()
        self._queue: list[_Pending] = []
        self._closed = False
        self.batch_sizes: Counter[int] = Counter()  # forward passes by batch size
        self._thread = threading.Thread(target=self._loop, name="policy-batcher", daemon=True)
        self._thread.start()

    def submit(self, request: Any) -> Any:
        """The model's output for ``request``, computed in some batch (blocks until then)."""
        item = _Pending(request)
        with self._condition:
            if self._closed:
                raise PolicyError("the policy server is shutting down")
            self._queue.append(item)
            self._condition.notify_all()
        item.done.wait()
        if item.error is not None:
            raise item.error
        return item.output

    def close(self) -> None:
        with self._condition:
            self._closed = True
            self._condition.notify_all()
        self._thread.join(timeout=30)

    def _loop(self) -> None:
        while True:
            with self._condition:
                while not self._queue and not self._closed:
                    self._condition.wait()
                if not self._queue:
                    return
                deadline = time.monotonic() + self.max_wait_s
                while len(self._queue) < min(self.max_batch, max(1, self._streams())) and not self._closed:
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        break
                    self._condition.wait(remaining)
                batch, self._queue = self._queue[: self.max_batch], self._queue[self.max_batch:]
            self._run(batch)

    def _run(self, batch: list[_Pending]) -> None:
        try:
            outputs = list(self._infer_batch([item.request for item in batch]))
            if len(outputs) != len(batch):
                raise PolicyError(f"infer_batch returned {len(outputs)} outputs for {len(batch)} requests")
        except Exception as exc:  # noqa: BLE001 - handed to the request's caller
            if len(batch) == 1:
                batch[0].error = exc
                batch[0].done.set()
            else:
                for item in batch:  # find the request that fails; the others get their outputs
                    self._run([item])
            return
        self.batch_sizes[len(batch)] += 1
        for item, output in zip(batch, outputs):
            item.output = output
            item.done.set()


def act_together(policies: Sequence[Any], observations: Sequence[Any]) -> list:
    """One action per (fork, observation), the model run once for all: what a batching server computes."""
    requests = [policy.prepare(observation) for policy, observation in zip(policies, observations, strict=True)]
    outputs = policies[0].infer_batch(requests) if requests else []
    return [policy.finish(output) for policy, output in zip(policies, outputs, strict=True)]
