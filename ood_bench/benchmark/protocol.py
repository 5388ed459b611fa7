"""The evaluation protocol: the ``protocol`` and ``episode`` blocks of ``scenes/suites.yaml``.

    protocol      how an episode is simulated and how long it lasts: ``sim_freq`` (physics steps per second),
                  ``control_freq`` (policy actions per second), ``max_episode_steps`` (SIMPLER's TimeLimit;
                  the metrics at the last step count). SimplerEnv does not evaluate every policy alike (its
                  Octo scripts run the physics at 501 Hz, RT-1 and OpenVLA at 513 Hz), so a policy published
                  with another protocol states only what differs in the ``protocol:`` of its
                  ``policies/<name>.yaml``; ``resolve`` fills in the rest from here.
    instruction   the language instruction, a template over the target's catalogue prompt (``assets/simpler``, ``assets/ycb``)
    table_height  top of the table in metres (SIMPLER's ``scene_table_height``)

Plain data, no simulator import: the env, the runner, the CLI, the policies and the layout generator all
read these values from here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any

from . import data
from .errors import DataError, OodBenchError

KEYS = ("sim_freq", "control_freq", "max_episode_steps")


class ProtocolError(OodBenchError, ValueError):
    """A protocol value that is missing, unknown or out of range; the message names where it came from."""


@dataclass(frozen=True)
class Protocol:
    sim_freq: int  # physics steps per second
    control_freq: int  # policy actions per second; the controller runs sim_freq // control_freq substeps each
    max_episode_steps: int  # control steps per episode, unless the policy ends it

    def __post_init__(self) -> None:
        for key in KEYS:
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ProtocolError(f"{key} must be a positive integer, got {value!r}")
        if self.sim_freq % self.control_freq:
            raise ProtocolError(
                f"sim_freq {self.sim_freq} must be a multiple of control_freq {self.control_freq}"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control step (513 Hz / 3 Hz = 171; 501 Hz / 3 Hz = 167)."""
        return self.sim_freq // self.control_freq

    def as_dict(self) -> dict[str, int]:
        return asdict(self)

    def label(self) -> str:
        return f"{self.sim_freq} Hz sim, {self.control_freq} Hz control, {self.max_episode_steps} steps"

    def updated(self, changes: Any, source: str = "protocol") -> Protocol:
        """This protocol with the values the mapping ``changes`` states instead (None: no change), checked."""
        if changes is None:
            return self
        if not isinstance(changes, Mapping):
            raise ProtocolError(f"{source}: expected a mapping of some of {', '.join(KEYS)}, got {changes!r}")
        return Protocol.from_mapping({**self.as_dict(), **changes}, source)

    @classmethod
    def from_mapping(cls, value: Any, source: str = "protocol") -> Protocol:
        """The protocol a complete mapping states (the data file's, a run's or a served policy's)."""
        if not isinstance(value, Mapping):
            raise ProtocolError(f"{source}: expected a mapping of {', '.join(KEYS)}, got {value!r}")
        unknown = sorted(map(str, set(value) - set(KEYS)))
        missing = [key for key in KEYS if key not in value]
        if unknown or missing:
            problems = [f"unknown {', '.join(unknown)}"] * bool(unknown) + [f"missing {', '.join(missing)}"] * bool(missing)
            raise ProtocolError(f"{source}: {'; '.join(problems)} (expected {', '.join(KEYS)})")
        try:
            return cls(**{key: value[key] for key in KEYS})
        except ProtocolError as exc:
            raise ProtocolError(f"{source}: {exc}") from None


@lru_cache(maxsize=1)
def default() -> Protocol:
    """The benchmark's protocol (SIMPLER's visual matching: 513 Hz physics, 3 Hz control, 80 steps)."""
    try:
        return Protocol.from_mapping(data.suites_yaml().get("protocol"), source="scenes/suites.yaml protocol")
    except ProtocolError as exc:
        raise DataError(str(exc)) from None


def resolve(*stated: Any, source: str = "protocol") -> Protocol:
    """The protocol a policy runs under, the one place it is worked out: the benchmark's, with each mapping of
    ``stated`` in turn replacing the values it states (a policy YAML's ``protocol:``, an override such as
    ``--max-steps``, or a served policy's whole protocol; None states nothing)."""
    out = default()
    for changes in stated:
        out = out.updated(changes, source)
    return out


def horizon() -> int:
    """Control steps per episode under the benchmark's protocol (the registered env ids' time limit)."""
    return default().max_episode_steps


def _episode() -> dict:
    return data.suites_yaml()["episode"]


def table_height() -> float:
    return float(_episode()["table_height"])


def instruction(prompt: str) -> str:
    """``"pick coke can"`` for the prompt name ``"coke can"``."""
    return _episode()["instruction"].format(prompt=prompt)
