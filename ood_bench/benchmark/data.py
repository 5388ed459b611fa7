"""The benchmark's data files, each parsed once: ``scenes/suites.yaml`` and the YAML files beside it.

Every benchmark fact is stated once in a data file (``scenes/``, ``assets/``, ``policies/``, ``results/paper/``)
and derived from there; this module is how the code reads the YAML ones (``paths.data_file`` finds them in a
wheel or a checkout), with a one-line ``DataError`` naming a file that is missing or malformed.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml

from . import paths
from .errors import DataError


def load_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as err:
        raise DataError(f"cannot read {path}: {' '.join(str(err).split())}") from None


@lru_cache(maxsize=1)
def suites_yaml() -> dict:
    """``scenes/suites.yaml``: the protocol, the episode facts, the grids, robot textures, suites and groups."""
    return load_yaml(paths.data_file("scenes", "suites.yaml"))
