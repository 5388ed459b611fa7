"""The protocol every episode follows: the ``episode`` block of ``scenes/suites.yaml``.

    horizon       control steps per episode (SIMPLER's TimeLimit); the metrics at the last step count
    instruction   the language instruction, a template over the target's prompt name (``scenes/objects.yaml``)
    table_height  top of the table in metres (SIMPLER's ``scene_table_height``)

Plain data, no simulator import: the env, the runner, the CLI, the scripted policy and the layout generator
all read these values from here.
"""

from __future__ import annotations

from functools import lru_cache

import yaml

from . import paths
from .errors import DataError


@lru_cache(maxsize=1)
def suites_file() -> dict:
    """``scenes/suites.yaml``, parsed once."""
    path = paths.data_file("scenes", "suites.yaml")
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise DataError(f"cannot read {path}: {' '.join(str(err).split())}") from None


def _episode() -> dict:
    return suites_file()["episode"]


def horizon() -> int:
    return int(_episode()["horizon"])


def table_height() -> float:
    return float(_episode()["table_height"])


def instruction(prompt: str) -> str:
    """``"pick coke can"`` for the prompt name ``"coke can"``."""
    return _episode()["instruction"].format(prompt=prompt)
