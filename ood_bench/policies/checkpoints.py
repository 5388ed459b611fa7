"""Where a checkpoint setting points: a local directory or a model-hub id."""

from __future__ import annotations

import os
from pathlib import Path

CHECKPOINT_DIR_ENV = "OOD_BENCH_CHECKPOINT_DIR"


def local_checkpoint(value: str) -> Path | None:
    """The local directory ``value`` names, or None.

    ``value`` is tried as a path (``~`` expanded, relative to the working directory), then
    relative to ``$OOD_BENCH_CHECKPOINT_DIR`` when that is set.
    """
    path = Path(value).expanduser()
    if path.exists():
        return path
    root = os.environ.get(CHECKPOINT_DIR_ENV)
    if root and not path.is_absolute():
        candidate = Path(root).expanduser() / path
        if candidate.exists():
            return candidate
    return None


def looks_like_path(value: str) -> bool:
    """True for values that can only be a filesystem path, never a hub id ``owner/name``."""
    return (
        value.startswith(("/", "./", "../", "~"))
        or value.count("/") > 1
        or os.sep != "/" and os.sep in value
    )
