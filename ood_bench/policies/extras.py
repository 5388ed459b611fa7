"""Lazy imports of the optional frameworks, failing with a one-line fix, and what their models share."""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

from .base import PolicyError, PolicyUnavailable, one_line


def require(module: str, *, policy: str, extra: str) -> ModuleType:
    """Import ``module`` or raise PolicyUnavailable naming the extra that provides it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise PolicyUnavailable(
            f"{policy} needs its framework, in its own environment: bash scripts/setup_policy_env.sh {extra} "
            f"builds .venv-{extra}; serve the policy from there (cannot import {module}: {exc})"
        ) from exc


def torch_device(torch: Any, device: str) -> Any:
    """``auto`` (CUDA when there is one, else the CPU), ``cpu``, ``cuda`` or ``cuda:N`` as a torch device."""
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    try:
        return torch.device(device)
    except RuntimeError as exc:
        raise PolicyError(f"invalid device {device!r}: {one_line(exc)}") from exc
