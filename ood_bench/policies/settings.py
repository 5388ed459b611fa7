"""Typed, validated views of a policy config, one dataclass per adapter.

A policy config (``policies/<name>.yaml``) is a flat mapping. The keys every config has are
``COMMON_KEYS``; the others are the adapter's settings, read into the adapter's frozen dataclass
by ``settings_from_config``, which rejects unknown keys (typos) and missing required ones. The
dataclasses check their own values in ``__post_init__`` with the helpers below. Nothing here
imports a framework, so configs are validated without loading any model.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

from .base import PolicyError

COMMON_KEYS = frozenset({"name", "display_name", "adapter", "description", "protocol"})

S = TypeVar("S")


def settings_from_config(cls: type[S], config: Mapping[str, Any]) -> S:
    """Build the adapter settings ``cls`` from a config; raise PolicyError on a bad config."""
    source = f"policy {config.get('name', '?')!r}"
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(config) - names - COMMON_KEYS)
    if unknown:
        raise PolicyError(
            f"{source}: unknown setting(s) {', '.join(unknown)} for adapter "
            f"{config.get('adapter', '?')!r}; known: {', '.join(sorted(names))}"
        )
    required = [f.name for f in dataclasses.fields(cls) if _is_required(f) and f.name not in config]
    if required:
        raise PolicyError(f"{source}: missing setting(s) {', '.join(required)}")
    try:
        return cls(**{key: config[key] for key in names if key in config})
    except (TypeError, ValueError) as exc:
        raise PolicyError(f"{source}: {exc}") from exc


def _is_required(field: dataclasses.Field) -> bool:
    return field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING


def check_choice(key: str, value: Any, choices: Iterable[Any]) -> None:
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"{key} must be one of {', '.join(map(repr, choices))}, got {value!r}")


def check_positive_int(key: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{key} must be a positive integer, got {value!r}")


def check_number(key: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{key} must be a number, got {value!r}")


def check_text(key: str, value: Any) -> None:
    if not isinstance(value, str) or not value:
        raise ValueError(f"{key} must be a non-empty string, got {value!r}")


def as_size(key: str, value: Any) -> tuple[int, int]:
    """A (width, height) pair of positive ints, from a YAML list."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValueError(f"{key} must be [width, height], got {value!r}")
    for v in value:
        check_positive_int(key, v)
    return int(value[0]), int(value[1])


@dataclasses.dataclass(frozen=True, kw_only=True)
class LearnedSettings:
    """The settings every learned adapter has; the policy YAML states their values."""

    checkpoint: str
    image_size: tuple[int, int]  # width, height
    resize: str
    gripper: str
    history: int = 1
    ensemble: int = 1
    action_scale: float = 1.0


def check_learned(settings: LearnedSettings, *, resize: Iterable[str], gripper: Iterable[str]) -> None:
    """Checks the ``LearnedSettings`` fields: checkpoint, image size, resize, gripper mode, action scale."""
    check_text("checkpoint", settings.checkpoint)
    set_frozen(settings, "image_size", as_size("image_size", settings.image_size))
    check_choice("resize", settings.resize, resize)
    check_choice("gripper", settings.gripper, gripper)
    check_number("action_scale", settings.action_scale)


def set_frozen(obj: object, key: str, value: Any) -> None:
    """Normalise a field of a frozen dataclass inside its ``__post_init__``."""
    object.__setattr__(obj, key, value)
