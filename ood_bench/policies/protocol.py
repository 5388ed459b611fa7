"""The evaluation protocol a policy was published with: physics and control frequency, episode length.

SimplerEnv does not evaluate every policy alike: its Octo scripts run the simulator at 501 Hz, its RT-1 and
OpenVLA scripts at 513 Hz, all at 3 Hz control for 80 steps. So the protocol is part of a policy's config
(``protocol:`` in ``policies/<name>.yaml``); the runner builds the env with it and records it in run.json
and in every record, and ``ood-bench list policies`` shows it. A served policy sends its protocol to the
client with its description, so a run through ``remote://`` applies the served policy's protocol.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from .base import PolicyError

KEYS = ("sim_freq", "control_freq", "max_episode_steps")


@dataclass(frozen=True)
class Protocol:
    sim_freq: int  # physics steps per second
    control_freq: int  # policy actions per second; the controller runs sim_freq // control_freq substeps each
    max_episode_steps: int  # control steps per episode, unless the policy ends it

    def __post_init__(self) -> None:
        for key in KEYS:
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise PolicyError(f"protocol {key} must be a positive integer, got {value!r}")
        if self.sim_freq % self.control_freq:
            raise PolicyError(
                f"protocol sim_freq {self.sim_freq} must be a multiple of control_freq {self.control_freq}"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control step (513 Hz / 3 Hz = 171; 501 Hz / 3 Hz = 167)."""
        return self.sim_freq // self.control_freq

    def as_dict(self) -> dict[str, int]:
        return asdict(self)

    def label(self) -> str:
        return f"{self.sim_freq} Hz sim, {self.control_freq} Hz control, {self.max_episode_steps} steps"

    @classmethod
    def from_mapping(cls, value: Any, source: str = "protocol") -> Protocol:
        if not isinstance(value, Mapping):
            raise PolicyError(f"{source}: expected a mapping of {', '.join(KEYS)}, got {value!r}")
        unknown = sorted(set(value) - set(KEYS))
        missing = [key for key in KEYS if key not in value]
        if unknown or missing:
            problems = [f"unknown {', '.join(unknown)}"] * bool(unknown) + [f"missing {', '.join(missing)}"] * bool(missing)
            raise PolicyError(f"{source}: {'; '.join(problems)} (expected {', '.join(KEYS)})")
        try:
            return cls(**{key: value[key] for key in KEYS})
        except PolicyError as exc:
            raise PolicyError(f"{source}: {exc}") from None


def protocol_of(config: Mapping[str, Any]) -> Protocol:
    """The protocol of a policy config (``config["protocol"]``), checked."""
    name = config.get("name", "?")
    if "protocol" not in config:
        raise PolicyError(f"policy {name!r} has no protocol (sim_freq, control_freq, max_episode_steps) in its config")
    return Protocol.from_mapping(config["protocol"], source=f"policy {name!r} protocol")
