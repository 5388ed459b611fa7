"""Named suites: fixed, numbered lists of episode specs, read from ``scenes/suites.yaml``.

A suite (the paper says "setting": ``horizontal``, ..., ``single``, ``distractor``) expands into
episodes with stable, human-readable ids (``horizontal/042``, ``single/pear/007``,
``distractor/tomato_soup_can/035``), each fully described by an ``EpisodeSpec`` plus the labels a results
table needs (suite, target, orientation, position, robot texture, prompt). ``Suite`` tells which
paper table a suite belongs to and how its columns are labelled. Nothing here imports the simulator.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import catalogue, data, paths
from .episode import COKE_CAN_ORIENTATIONS, EpisodeSpec, PlacedObject
from .errors import OodBenchError


class SuiteError(OodBenchError, KeyError):
    """An unknown suite or episode, or a suite whose data is incomplete."""


@dataclass(frozen=True)
class Episode:
    """One numbered episode of a suite: its id, its spec, and its labels."""

    id: str
    suite: str
    target: str
    prompt: str
    spec: EpisodeSpec
    grid_index: int  # position index in the grid (x outer, y inner)

    @property
    def robot_texture(self) -> str:
        return self.spec.robot_texture

    def labels(self) -> dict:
        return dict(
            episode_id=self.id, suite=self.suite, target=self.target, prompt=self.prompt,
            orientation=self.spec.orientation, obj_x=self.spec.target.xy[0], obj_y=self.spec.target.xy[1],
            robot_texture=self.spec.robot_texture,
            distractor_ids=[d.object_id for d in self.spec.distractors], seed=self.spec.seed,
        )


@dataclass(frozen=True)
class Suite:
    """A suite as the paper's tables see it: its table (``"I"`` or ``"II"``), header label and targets."""

    name: str
    table: str
    label: str
    targets: tuple[str, ...]


def suites_file() -> dict:
    return data.suites_yaml()


def groups() -> dict[str, list[str]]:
    """Suites made of suites (``coke_can``, ``ood``, ``all``) -> their member suites."""
    return {name: list(members) for name, members in suites_file()["groups"].items()}


def definitions(table: str | None = None) -> list[Suite]:
    """Every suite as a ``Suite`` (of one paper table when ``table`` is given), in the file's order."""
    out = []
    for name, spec in suites_file()["suites"].items():
        targets = ("coke_can",) if spec["kind"] == "coke_can" else tuple(catalogue.ood_targets())
        suite = Suite(name, str(spec["table"]), str(spec.get("label", name)), targets)
        if table is None or suite.table == table:
            out.append(suite)
    return out


def target_label(target: str) -> str:
    """The target's label in table headers (its catalogue entry's ``target.label``, else its id)."""
    column = catalogue.catalogue()[target].target if target in catalogue.catalogue() else None
    return column.label if column else target


def targets() -> list[str]:
    """Every target of some suite, in the file's order."""
    return list(dict.fromkeys(t for s in definitions() for t in s.targets))


def grid_positions(name: str) -> list[tuple[float, float]]:
    g = suites_file()["grids"][name]
    xs, ys = np.linspace(*g["x"][:2], int(g["x"][2])), np.linspace(*g["y"][:2], int(g["y"][2]))
    return [(float(x), float(y)) for x in xs for y in ys]


def robot_textures() -> list[str]:
    return list(suites_file()["robot_textures"])


def suite_names() -> list[str]:
    data = suites_file()
    return list(data["suites"]) + list(data["groups"])


def layouts_path(filename: str):
    return paths.data_file("scenes", filename)


@lru_cache(maxsize=4)
def load_layouts(filename: str) -> dict:
    path = layouts_path(filename)
    if not path.exists():
        raise SuiteError(f"missing layout file scenes/{filename}; generate it with scripts/generate_distractor_layouts.py")
    return json.loads(path.read_text())


def _grid_episodes(name: str, spec: dict, target: str, quat, orientation: str, layouts: dict | None,
                   id_prefix: str) -> list[Episode]:
    """The episodes of one target on the suite's grid, robot texture outer, then grid position."""
    out = []
    positions = grid_positions(spec["grid"])
    prompt = catalogue.prompt_for(target)
    for t, texture in enumerate(robot_textures()):
        for i, xy in enumerate(positions):
            eid = f"{id_prefix}/{t * len(positions) + i:03d}"
            distractors = ()
            if layouts is not None:
                if eid not in layouts:
                    raise SuiteError(f"scenes/{spec['layouts']} has no layout for {eid}")
                distractors = tuple(PlacedObject.from_dict(d) for d in layouts[eid]["distractors"])
            episode = EpisodeSpec(target=PlacedObject(target, xy, quat), robot_texture=texture,
                                  orientation=orientation, distractors=distractors, episode_id=eid)
            out.append(Episode(eid, name, target, prompt, episode, i))
    return out


def expand(name: str, with_distractors: bool = True) -> list[Episode]:
    """The episodes of one suite; ``with_distractors=False`` leaves out the distractors (layout generation)."""
    data = suites_file()
    spec = data["suites"][name]
    if spec["kind"] == "coke_can":
        orientation = spec["orientation"]
        return _grid_episodes(name, spec, "coke_can", COKE_CAN_ORIENTATIONS[orientation], orientation, None, name)
    layouts = load_layouts(spec["layouts"])["episodes"] if spec.get("layouts") and with_distractors else None
    return [e for target in catalogue.ood_targets()
            for e in _grid_episodes(name, spec, target, catalogue.get(target).rest_quat, "canonical", layouts,
                                    f"{name}/{target}")]


def episodes(suite: str) -> list[Episode]:
    """Every episode of a suite (or a group of suites), in order."""
    return list(_episodes(suite))


@lru_cache(maxsize=None)
def _episodes(suite: str) -> tuple[Episode, ...]:
    data = suites_file()
    if suite in data["groups"]:
        return tuple(e for member in data["groups"][suite] for e in _episodes(member))
    if suite not in data["suites"]:
        raise SuiteError(f"unknown suite {suite!r}; known: {', '.join(suite_names())}")
    return tuple(expand(suite))


def filter_episodes(items: list[Episode], target: str | None = None, robot_texture: str | None = None,
                    position: int | None = None, ids: list[str] | None = None, limit: int | None = None) -> list[Episode]:
    """Select episodes by target, robot texture, grid position index, or explicit ids (in suite order)."""
    out = items
    if target:
        out = [e for e in out if e.target == target]
    if robot_texture:
        out = [e for e in out if e.robot_texture == robot_texture]
    if position is not None:
        out = [e for e in out if e.grid_index == position]
    if ids:
        known = {e.id for e in out}
        missing = [i for i in ids if i not in known]
        if missing:
            raise SuiteError(f"unknown episode {missing[0]!r} in this selection")
        wanted = set(ids)
        out = [e for e in out if e.id in wanted]
    if limit is not None:
        out = out[:limit]
    return out


@lru_cache(maxsize=1)
def _index() -> dict[str, Episode]:
    return {e.id: e for suite in suites_file()["suites"] for e in _episodes(suite)}


def find_episode(episode_id: str) -> Episode:
    try:
        return _index()[episode_id]
    except KeyError:
        raise SuiteError(f"unknown episode {episode_id!r}; ids look like horizontal/042 or distractor/pear/017") from None


def episodes_per_target(name: str) -> int:
    """Episodes of one target in suite ``name``: grid positions x robot textures (36 in the OOD suites)."""
    return len(grid_positions(suites_file()["suites"][name]["grid"])) * len(robot_textures())
