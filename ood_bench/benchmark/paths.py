"""Where ood-bench reads its data files, keeps its asset cache and writes its runs.

The data files (``scenes/``, ``policies/``, ``assets/`` metadata and ``results/paper/``) are package
resources. A wheel carries them inside the package as ``ood_bench/data/<folder>`` (``pyproject.toml``
force-includes the repository's top-level folders there); an editable install has no such folder and reads
them where they are kept, at the top of its checkout. Either way ``data_file`` is the one way to them.

Runs are written under ``./results`` of the working directory, or ``$OOD_BENCH_RESULTS``; downloaded and
prepared assets live in ``~/.cache/ood-bench``, or ``$OOD_BENCH_CACHE``.
"""

from __future__ import annotations

import os
from functools import lru_cache
from importlib import resources
from pathlib import Path

from .errors import DataError

DATA_FOLDERS = ("scenes", "policies", "assets", "results/paper")

ENV_CACHE = "OOD_BENCH_CACHE"
ENV_MIRROR = "OOD_BENCH_ASSET_MIRROR"
ENV_RESULTS = "OOD_BENCH_RESULTS"


@lru_cache(maxsize=1)
def data_root() -> Path:
    """The folder holding ``scenes/``, ``policies/``, ``assets/`` and ``results/paper/``."""
    package = Path(str(resources.files("ood_bench")))
    for root in (package / "data", package.parent):  # installed wheel, then editable checkout
        if all((root / folder).is_dir() for folder in DATA_FOLDERS):
            return root
    raise DataError(f"ood-bench's data files ({', '.join(DATA_FOLDERS)}) are not installed beside {package}; "
                    f"reinstall ood-bench")


def data_file(*parts: str) -> Path:
    """A data file or folder by its path in the repository, e.g. ``data_file("scenes", "suites.yaml")``."""
    return data_root().joinpath(*parts)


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
    """Where runs are written and read: ``$OOD_BENCH_RESULTS``, or ``results/`` of the working directory."""
    root = os.environ.get(ENV_RESULTS)
    return Path(root).expanduser() if root else Path.cwd() / "results"
