"""Where ood-bench finds its data files and keeps its asset cache."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_ROOT = PACKAGE_DIR.parent

ASSETS_DIR = REPO_ROOT / "assets"  # committed metadata: manifest, YCB object metadata
SCENES_DIR = REPO_ROOT / "scenes"  # committed layout data: episode grids, distractor layouts
POLICIES_DIR = REPO_ROOT / "policies"  # one config file per named policy
RESULTS_DIR = REPO_ROOT / "results"  # paper reference numbers; runs write here by default

ENV_CACHE = "OOD_BENCH_CACHE"
ENV_MIRROR = "OOD_BENCH_ASSET_MIRROR"
ENV_RESULTS = "OOD_BENCH_RESULTS"


def cache_dir() -> Path:
    """Root of the downloaded and prepared assets (``$OOD_BENCH_CACHE`` or ``~/.cache/ood-bench``)."""
    root = os.environ.get(ENV_CACHE)
    return Path(root).expanduser() if root else Path.home() / ".cache" / "ood-bench"


def raw_dir() -> Path:
    """Upstream files exactly as published, laid out as ``<owner>/<repo>/<path>``."""
    return cache_dir() / "raw"


def prepared_dir() -> Path:
    """Files the environments load, derived from ``raw_dir()`` by ``ood-bench assets prepare``."""
    return cache_dir() / "prepared"


def results_root() -> Path:
    root = os.environ.get(ENV_RESULTS)
    return Path(root).expanduser() if root else RESULTS_DIR
