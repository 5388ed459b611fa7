"""Named suites: fixed, numbered lists of episode specs, read from ``scenes/``.

A suite expands into episodes with stable, human-readable ids (``horizontal/042``, ``single/pear/007``,
``distractor/tomato_soup_can/035``), each fully described by an ``EpisodeSpec`` plus the labels a results
table needs (setting, target, orientation, position, robot texture, prompt). Nothing here imports the
simulator.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import yaml

from . import paths
from .episode import COKE_CAN_ORIENTATIONS, EpisodeSpec, PlacedObject

SUITES_PATH = paths.SCENES_DIR / "suites.yaml"


class SuiteError(KeyError):
    def __str__(self):
        return self.args[0]


@dataclass(frozen=True)
class Episode:
    """One numbered episode of a suite: its id, its spec, and its labels."""

    id: str
    suite: str
    setting: str  # horizontal | vertical | standing | single | distractor
    target: str
    prompt: str
    spec: EpisodeSpec
    grid_index: int  # position index in the grid (x outer, y inner)

    @property
    def robot_texture(self) -> str:
        return self.spec.robot_texture

    def labels(self) -> dict:
        return dict(
            episode_id=self.id, suite=self.suite, setting=self.setting, target=self.target, prompt=self.prompt,
            orientation=self.spec.orientation, obj_x=self.spec.target.xy[0], obj_y=self.spec.target.xy[1],
            robot_texture=self.spec.robot_texture,
            distractor_ids=[d.object_id for d in self.spec.distractors], seed=self.spec.seed,
        )


@lru_cache(maxsize=1)
def suites_file() -> dict:
    return yaml.safe_load(SUITES_PATH.read_text())


def grid_positions(name: str) -> list[tuple[float, float]]:
    g = suites_file()["grids"][name]
    xs, ys = np.linspace(*g["x"][:2], int(g["x"][2])), np.linspace(*g["y"][:2], int(g["y"][2]))
    return [(float(x), float(y)) for x in xs for y in ys]


def robot_textures() -> list[str]:
    return list(suites_file()["robot_textures"])


def suite_names() -> list[str]:
    data = suites_file()
    return list(data["suites"]) + list(data["groups"])


@lru_cache(maxsize=None)
def prompt_name(object_id: str) -> str:
    catalogue = yaml.safe_load((paths.SCENES_DIR / "objects.yaml").read_text())["objects"]
    return catalogue[object_id]["prompt"]


@lru_cache(maxsize=4)
def load_layouts(filename: str) -> dict:
    path = paths.SCENES_DIR / filename
    if not path.exists():
        raise SuiteError(f"missing layout file scenes/{filename}; generate it with scripts/generate_distractor_layouts.py")
    return json.loads(path.read_text())


def _coke_can_episodes(name: str, spec: dict) -> list[Episode]:
    out = []
    positions = grid_positions(spec["grid"])
    quat = COKE_CAN_ORIENTATIONS[spec["orientation"]]
    for t, texture in enumerate(robot_textures()):
        for i, xy in enumerate(positions):
            n = t * len(positions) + i
            eid = f"{name}/{n:03d}"
            episode = EpisodeSpec(target=PlacedObject("coke_can", xy, quat), robot_texture=texture,
                                  orientation=spec["orientation"], episode_id=eid)
            out.append(Episode(eid, name, spec["orientation"], "coke_can", f"pick {prompt_name('coke_can')}", episode, i))
    return out


def _ood_episodes(name: str, spec: dict) -> list[Episode]:
    data = suites_file()
    layouts = load_layouts(spec["layouts"])["episodes"] if spec.get("layouts") else {}
    out = []
    positions = grid_positions(spec["grid"])
    for target in spec["targets"]:
        quat = tuple(data["ood_targets"][target]["quat"])
        for t, texture in enumerate(robot_textures()):
            for i, xy in enumerate(positions):
                n = t * len(positions) + i
                eid = f"{spec['setting']}/{target}/{n:03d}"
                distractors = ()
                if spec.get("layouts"):
                    if eid not in layouts:
                        raise SuiteError(f"scenes/{spec['layouts']} has no layout for {eid}")
                    distractors = tuple(PlacedObject.from_dict(d) for d in layouts[eid]["distractors"])
                episode = EpisodeSpec(target=PlacedObject(target, xy, quat), robot_texture=texture,
                                      orientation="canonical", distractors=distractors, episode_id=eid)
                out.append(Episode(eid, name, spec["setting"], target, f"pick {prompt_name(target)}", episode, i))
    return out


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
    spec = data["suites"][suite]
    return tuple(_coke_can_episodes(suite, spec) if spec["kind"] == "coke_can" else _ood_episodes(suite, spec))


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
