"""Lazy imports of the optional frameworks, failing with a one-line fix."""

from __future__ import annotations

import importlib
from types import ModuleType

from .base import PolicyUnavailable


def require(module: str, *, policy: str, extra: str) -> ModuleType:
    """Import ``module`` or raise PolicyUnavailable naming the extra that provides it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise PolicyUnavailable(
            f"{policy} needs its framework, in its own environment: bash scripts/setup_policy_env.sh {extra} "
            f"builds .venv-{extra}; serve the policy from there (cannot import {module}: {exc})"
        ) from exc
