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
            f"{policy} needs the '{extra}' extra: pip install 'ood-bench[{extra}]' "
            f"(cannot import {module}: {exc})"
        ) from exc
