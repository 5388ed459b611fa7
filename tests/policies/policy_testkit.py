"""Deterministic, stateful toy policies for the registry and remote-policy tests."""

from __future__ import annotations

import threading
import time
from contextlib import contextmanager

import numpy as np

from ood_bench.policies.base import Policy, observation_rgb


class CountingPolicy(Policy):
    """Action = [mean red / 255, step count since reset, len(instruction), 0, 0, 0, gripper].

    The count makes the action depend on per-episode state, so a server that shared state
    between connections would be caught. ``config["gripper"]`` sets the gripper value, and an
    instruction containing "sleep" makes ``act`` sleep ``config["sleep_s"]`` seconds; one
    containing "fail" makes it raise ValueError; ``terminate_after`` ends episodes.
    """

    def __init__(self, config=None):
        super().__init__({"name": "counting", "gripper": 0.5, "sleep_s": 0.0, "terminate_after": 0, **(config or {})})
        self.count = 0

    def reset(self, instruction):
        self._instruction = instruction
        self.count = 0

    def act(self, observation):
        instruction = self._follow_instruction(observation)
        if "fail" in instruction:
            raise ValueError("asked to fail")
        if "sleep" in instruction:
            time.sleep(self.config["sleep_s"])
        self.count += 1
        red = float(observation_rgb(observation)[..., 0].mean()) / 255.0
        return np.array([red, self.count, len(instruction), 0.0, 0.0, 0.0, self.config["gripper"]])

    def should_terminate(self):
        limit = self.config["terminate_after"]
        return bool(limit) and self.count >= limit


class BatchingCountingPolicy(CountingPolicy):
    """CountingPolicy in the three phases of a batching policy (``batching.py``); forks share ``calls``, which
    keeps the size of every ``infer_batch`` call, and count the forks made (a refused client makes none)."""

    def __init__(self, config=None):
        super().__init__(config)
        self.calls = {"batches": [], "forks": 0, "infer": 0}

    @property
    def can_batch(self):
        return True

    def fork(self):
        twin = BatchingCountingPolicy(self.config)
        twin.calls = self.calls
        self.calls["forks"] += 1
        return twin

    def act(self, observation):
        return self.finish(self.infer(self.prepare(observation)))

    def prepare(self, observation):
        instruction = self._follow_instruction(observation)
        self.count += 1
        return (float(observation_rgb(observation)[..., 0].mean()) / 255.0, self.count, instruction)

    def infer(self, request):
        self.calls["infer"] += 1
        red, count, instruction = request
        if "fail" in instruction:
            raise ValueError("asked to fail")
        if "sleep" in instruction:
            time.sleep(self.config["sleep_s"])
        return np.array([red, count, len(instruction), 0.0, 0.0, 0.0, self.config["gripper"]])

    def infer_batch(self, requests):
        self.calls["batches"].append(len(requests))
        return [self.infer(request) for request in requests]

    def finish(self, output):
        return output


def frame(red: int, shape=(512, 640, 3)) -> np.ndarray:
    image = np.zeros(shape, dtype=np.uint8)
    image[..., 0] = red
    return image


def observation(red: int, step: int, instruction: str = "pick coke can") -> dict:
    return {
        "rgb": frame(red),
        "instruction": instruction,
        "step": step,
        "state": {"tcp_pose": np.arange(7, dtype=np.float32), "grasped": np.bool_(False), "height": 0.87},
    }


@contextmanager
def running_server(policy, port=0, **options):
    """``policy`` served by a ``PolicyServer`` on 127.0.0.1 in a thread (``options``: token, max_batch, ...),
    shut down after the block."""
    from ood_bench.policies.serving.server import PolicyServer

    server = PolicyServer(policy, "127.0.0.1", port, **options)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        thread.join(timeout=10)
        assert not thread.is_alive()


def concurrent_episodes(uri, instructions, token=None, steps=5, make_observation=None):
    """One client per instruction, each running an episode of ``steps`` acts, all clients stepping together
    (a barrier before each act); returns ({client: actions (steps, 7)}, {client: first error})."""
    from ood_bench.policies import PolicyError
    from ood_bench.policies.serving.client import RemotePolicy

    make_observation = make_observation or (lambda i, step, text: observation(40 * i + 10 * step, step, text))
    barrier = threading.Barrier(len(instructions))
    actions, errors = {}, {}

    def client(i, instruction):
        remote = RemotePolicy(uri, token=token)
        try:
            remote.reset(instruction)
            rows = []
            for step in range(steps):
                barrier.wait(timeout=60)
                try:
                    rows.append(remote.act(make_observation(i, step, instruction)))
                except PolicyError as exc:
                    errors.setdefault(i, str(exc))
            actions[i] = np.stack(rows) if rows else None
        finally:
            remote.close()

    threads = [threading.Thread(target=client, args=(i, text)) for i, text in enumerate(instructions)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    return actions, errors
