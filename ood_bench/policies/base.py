"""The policy protocol every adapter implements, and the errors policies raise.

A policy turns one observation into one 7-D action for the Google-robot env:

    [world_vector (3, metres), rot_axangle (3, rotation vector in radians), gripper (1, in [-1, 1], +1 closes)]

as a float64 array of shape (7,). The runner calls ``reset(instruction)`` at the start of every
episode, then ``act(observation)`` once per control step, and stops early when
``should_terminate()`` turns true (only RT-1 predicts termination).

The observation the runner passes is a dict:

    {"rgb": uint8 array (512, 640, 3), overhead camera after the green screen,
     "instruction": str,
     "step": int, 0 at the first step of the episode,
     "episode_index": int, the episode's place in SimplerEnv's per-process loop (its grid position, x outer,
                      y inner; optional: only Octo's SimplerEnv-style PRNG reads it),
     "state": dict of privileged simulator state (only the scripted policy reads it)}

A policy that reads no image says so (``needs_image = False``, the scripted oracle): its episodes then run
physics only and its observations have no ``"rgb"``.

This module imports numpy only (and ``ood_bench.benchmark.errors`` and ``ood_bench.benchmark.protocol``, plain data), so that
``import ood_bench.policies`` works in a policy-only environment.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..benchmark import protocol
from ..benchmark.errors import OodBenchError

ACTION_SHAPE = (7,)


class PolicyError(OodBenchError):
    """Any failure of a policy: bad configuration, bad observation, failed inference."""


class UnknownPolicy(PolicyError, KeyError):
    """The name matches no ``policies/<name>.yaml`` file (also a KeyError, as a lookup failure)."""


class PolicyUnavailable(PolicyError):
    """The policy cannot be built here: an optional extra or its weights are missing.

    The message is one line that names the fix.
    """


class PolicyConnectionError(PolicyError):
    """A remote policy could not be reached, or its connection dropped."""


class PolicyTimeout(PolicyError):
    """A remote policy did not answer in time."""


class PolicyContractError(PolicyError):
    """The policy broke its interface: an action dict without ``world_vector``, an image of a shape it says it
    cannot take, ``step`` returning something other than ``(raw_action, action)``.

    Such a bug in the policy's code would repeat in every episode, so the runner does not record it as the
    episode's failure (as it does when a model raises or returns NaN): the run stops with this one line, and the
    episode it happened in gets no record.
    """


def one_line(text: object) -> str:
    """Collapse an error text to one line, for messages built from foreign exceptions."""
    return " ".join(str(text).split())


class Policy(abc.ABC):
    """Base class of every policy.

    Subclasses are constructed as ``cls(config)``, with ``config`` the dict read from
    ``policies/<name>.yaml`` (overrides applied), and implement ``reset`` and ``act``.
    """

    needs_image: bool = True  # act() reads observation["rgb"]; False: the env renders nothing for this policy

    def __init__(self, config: Mapping[str, Any] | None = None) -> None:
        self.config: dict[str, Any] = dict(config or {})
        self._instruction: str | None = None

    @abc.abstractmethod
    def reset(self, instruction: str) -> None:
        """Start a new episode with this language instruction; clears all per-episode state."""

    @abc.abstractmethod
    def act(self, observation: Mapping[str, Any]) -> np.ndarray:
        """Return the action for this observation: float64, shape (7,)."""

    def should_terminate(self) -> bool:
        """True when the policy asked to end the episode with its last action."""
        return False

    @property
    def can_batch(self) -> bool:
        """Whether the policy computes the actions of many forks in one forward pass (``batching.py``:
        ``prepare`` / ``infer_batch`` / ``finish``); the learned adapters do."""
        return False

    def act_batch(self, observations: Sequence[Mapping[str, Any]]) -> np.ndarray:
        """Actions for successive observations of this policy's one episode, shape (N, 7).

        Same result as calling ``act`` on each observation in order, with this policy's state
        carried from one to the next (learned policies keep per-episode state: gripper, history).
        Batching the steps of many episodes, one fork each, is ``batching.py``'s (``can_batch``).
        """
        if not observations:
            return np.zeros((0,) + ACTION_SHAPE, dtype=np.float64)
        return np.stack([self.act(observation) for observation in observations])

    def fork(self) -> Policy:
        """A policy built from the same config with fresh episode state.

        The default builds a new instance (loading the model again). Adapters whose model is
        heavy override this to share the loaded model between forks; the remote server gives
        each connection its own fork.
        """
        return type(self)(self.config)

    def close(self) -> None:
        """Release what the policy holds (models, connections). Safe to call twice."""

    def describe(self) -> dict[str, Any]:
        """A JSON-friendly snapshot of what this policy is, for the episode records."""
        cls = type(self)
        config = getattr(self, "config", {})
        return {
            "name": config.get("name", cls.__name__),
            "display_name": config.get("display_name"),
            "adapter": config.get("adapter"),
            "class": f"{cls.__module__}:{cls.__qualname__}",
            "checkpoint": config.get("checkpoint"),
            "protocol": protocol.resolve(config.get("protocol")).as_dict(),  # the whole protocol it runs under
            "needs_image": bool(self.needs_image),
            "config": _jsonable(config),
        }

    def __enter__(self) -> Policy:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def starts_new_episode(self, observation: Mapping[str, Any]) -> bool:
        """Whether ``act(observation)`` would reset first: it carries an instruction other than the episode's."""
        instruction = observation.get("instruction") if isinstance(observation, Mapping) else None
        return instruction is not None and instruction != getattr(self, "_instruction", None)

    # Helpers for subclasses ------------------------------------------------------------------

    def _follow_instruction(self, observation: Mapping[str, Any]) -> str:
        """Reset if the observation carries a new instruction (as SimplerEnv's wrappers do).

        Returns the instruction of the current episode; raises if there is none.
        """
        if self.starts_new_episode(observation):
            self.reset(str(observation["instruction"]))
        current = getattr(self, "_instruction", None)
        if current is None:
            raise PolicyError("reset(instruction) must be called before act()")
        return current


def observation_rgb(observation: Mapping[str, Any]) -> np.ndarray:
    """The observation's camera image, checked to be a uint8 (H, W, 3) array."""
    try:
        rgb = observation["rgb"]
    except KeyError:
        raise PolicyError("observation has no 'rgb' image") from None
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise PolicyError(f"observation 'rgb' must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}")
    return rgb


def _jsonable(value: Any) -> Any:
    """Tuples to lists, numpy scalars and arrays to Python values, recursively."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
