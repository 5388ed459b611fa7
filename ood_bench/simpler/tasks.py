"""SimplerEnv task names over ood-bench's suites, and which episode a SimplerEnv-style reset asks for (plain data).

SimplerEnv's Google-robot pick-coke-can tasks keep their names (``google_robot_pick_coke_can`` for any orientation,
``google_robot_pick_{horizontal,vertical,standing}_coke_can``); every OOD setting gets one per target and suite,
``google_robot_pick_<target>_<suite>`` (``google_robot_pick_pear_single``, ``..._tomato_soup_can_distractor``).
A task numbers its suites' episodes of its target in suite order: its episode N is the suite's episode
``<suite>[/<target>]/NNN`` (the generic coke-can task: horizontal 0-99, vertical 100-199, standing 200-299).

A reset's ``obj_init_options`` choose the episode as SimplerEnv's do:

- ``{"episode_id": N}``: the task's episode N, whole (position, robot texture, distractors);
- ``{"init_xy": [x, y]}`` (and, for the generic coke-can task, ``"orientation"``: SimplerEnv's ``lr_switch``,
  ``laid_vertically``, ``upright`` or our ``horizontal``, ``vertical``, ``standing``): the target dropped at
  that position, the robot in the texture ``make(..., urdf_version=...)`` chose. At a grid position it is the
  suite's episode there; elsewhere a new one, except in a suite with distractors, whose layouts exist only
  at its grid positions;
- nothing: the task's next episode, in order (0, 1, 2, ... from the env's first reset), so that a loop of N bare
  resets runs the first N episodes, as ``ood-bench run --limit N`` does.

Options this benchmark cannot honour (another model, scale, distractor set, an object rotation) are refused in
one line rather than ignored.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..benchmark import catalogue, suites
from ..benchmark.episode import (
    COKE_CAN_ORIENTATIONS,
    SIMPLER_ORIENTATION_FLAGS,
    EpisodeSpec,
    PlacedObject,
    coke_can_episode,
)
from ..benchmark.errors import OodBenchError, lookup

OPTION_KEYS = ("obj_init_options", "robot_init_options")
OBJECT_OPTION_KEYS = ("episode_id", "init_xy", "orientation")
XY_TOLERANCE = 1e-6  # metres: an xy this close to a grid position is that position


class SimplerTaskError(OodBenchError, ValueError):
    """An unknown task name, a keyword argument or reset option the SimplerEnv-compatible env does not take."""


@dataclass(frozen=True)
class Task:
    """A SimplerEnv-style task: the episodes of ``target`` in ``suite_names``; a coke-can task may fix the
    can's ``orientation``."""

    name: str
    suite_names: tuple[str, ...]
    target: str
    orientation: str | None = None  # the coke can's, if the task fixes it

    def episodes(self) -> list[suites.Episode]:
        return [e for s in self.suite_names for e in suites.episodes(s) if e.target == self.target]

    @property
    def has_layouts(self) -> bool:
        """Whether its episodes have distractors, whose layouts exist only at the grid's positions."""
        return any(suites.suites_file()["suites"][s].get("layouts") for s in self.suite_names)

    def select(self, options: dict | None, robot_texture: str, next_index: int
               ) -> tuple[EpisodeSpec, suites.Episode | None, int | None]:
        """The episode a reset's ``options`` ask for: (its spec, the task's episode it is or None, its number)."""
        options = dict(options or {})
        _refuse(set(options) - set(OPTION_KEYS), "reset option", OPTION_KEYS)
        chosen = dict(options.get("obj_init_options") or {})
        _refuse(set(chosen) - set(OBJECT_OPTION_KEYS), "obj_init_options key", OBJECT_OPTION_KEYS)
        episodes = self.episodes()
        if "episode_id" in chosen:
            if "init_xy" in chosen:
                raise SimplerTaskError("obj_init_options: give episode_id or init_xy, not both")
            index = _integer(chosen["episode_id"])
            if index is None or not 0 <= index < len(episodes):
                raise SimplerTaskError(f"{self.name} has episodes 0-{len(episodes) - 1}, not {chosen['episode_id']!r}")
            return episodes[index].spec, episodes[index], index
        if "init_xy" in chosen:
            return self._at(chosen["init_xy"], self._orientation(chosen.get("orientation")), robot_texture, episodes)
        if "orientation" in chosen:
            raise SimplerTaskError("obj_init_options orientation goes with init_xy (an episode_id fixes it)")
        index = next_index % len(episodes)
        return episodes[index].spec, episodes[index], index

    def _orientation(self, stated: Any) -> str:
        if self.target != "coke_can":
            if stated is not None:
                raise SimplerTaskError(f"{self.name}: the target rests in its catalogue pose; no orientation option")
            return "canonical"
        name = orientation_name(stated) if stated is not None else self.orientation
        if name is None:
            raise SimplerTaskError(f"{self.name} with init_xy needs obj_init_options orientation: "
                                   f"{', '.join(COKE_CAN_ORIENTATIONS)} (or SimplerEnv's flags)")
        if self.orientation is not None and name != self.orientation:
            raise SimplerTaskError(f"{self.name} lies the can {self.orientation}; google_robot_pick_coke_can takes "
                                   f"another orientation")
        return name

    def _at(self, xy: Any, orientation: str, robot_texture: str, episodes: list[suites.Episode]):
        try:
            xy = tuple(float(v) for v in np.ravel(np.asarray(xy, dtype=np.float64)))
        except (TypeError, ValueError):
            xy = ()
        if len(xy) != 2:
            raise SimplerTaskError(f"obj_init_options init_xy must be [x, y], got {xy!r}")
        for index, e in enumerate(episodes):
            if (e.robot_texture == robot_texture and e.spec.orientation == orientation
                    and np.allclose(e.spec.target.xy, xy, atol=XY_TOLERANCE)):
                return e.spec, e, index
        if self.has_layouts:
            positions = sorted({e.spec.target.xy for e in episodes})
            raise SimplerTaskError(f"{self.name}: distractor layouts exist only at the grid's positions "
                                   f"({', '.join(f'({x:.4f}, {y:.4f})' for x, y in positions)}); "
                                   f"{xy} is none of them")
        if self.target == "coke_can":
            return coke_can_episode(orientation, xy, robot_texture), None, None
        placed = PlacedObject(self.target, xy, catalogue.get(self.target).rest_quat)
        return EpisodeSpec(target=placed, robot_texture=robot_texture, orientation=orientation), None, None


def orientation_name(stated: Any) -> str:
    """Our coke-can orientation for a SimplerEnv orientation option (``lr_switch``, ``laid_vertically``,
    ``upright``, or one containing ``horizontal`` / ``standing``, as its env reads them) or one of ours."""
    text = str(stated)
    if text in COKE_CAN_ORIENTATIONS:
        return text
    by_flag = {flag: name for name, flag in SIMPLER_ORIENTATION_FLAGS.items()}
    if text in by_flag:
        return by_flag[text]
    for name in ("standing", "horizontal"):
        if name in text:
            return name
    raise SimplerTaskError(f"unknown coke-can orientation {stated!r}; known: {', '.join(COKE_CAN_ORIENTATIONS)}, "
                           f"{', '.join(by_flag)}")


def robot_texture_of(urdf_version: Any) -> str:
    """The robot texture SimplerEnv's ``urdf_version`` names (None or "" is the plain robot)."""
    texture = str(urdf_version) if urdf_version not in (None, "", "None") else "none"
    if texture not in suites.robot_textures():
        raise SimplerTaskError(f"unknown urdf_version {urdf_version!r}; known: \"\", "
                               f"{', '.join(t for t in suites.robot_textures() if t != 'none')}")
    return texture


def _refuse(unknown: set, what: str, known) -> None:
    if unknown:
        raise SimplerTaskError(f"{what}(s) {', '.join(sorted(map(str, unknown)))} not supported by this benchmark's "
                               f"scenes; known: {', '.join(known)}")


def _integer(value: Any) -> int | None:
    try:
        number = int(np.ravel([value])[0])
    except (TypeError, ValueError):
        return None
    return number if number == np.ravel([value])[0] else None


@lru_cache(maxsize=1)
def tasks() -> dict[str, Task]:
    """Every task name -> its task: SimplerEnv's coke-can ones, then one per OOD suite and target."""
    definitions = suites.definitions()
    coke = [s.name for s in definitions if s.targets == ("coke_can",)]
    orientations = {name: suites.suites_file()["suites"][name]["orientation"] for name in coke}
    out = {"google_robot_pick_coke_can": Task("google_robot_pick_coke_can", tuple(coke), "coke_can")}
    for name in coke:
        task = f"google_robot_pick_{orientations[name]}_coke_can"
        out[task] = Task(task, (name,), "coke_can", orientations[name])
    for suite in definitions:
        if suite.name in coke:
            continue
        for target in suite.targets:
            task = f"google_robot_pick_{target}_{suite.name}"
            out[task] = Task(task, (suite.name,), target)
    return out


def task(name: str) -> Task:
    return lookup(tasks(), name, SimplerTaskError, "task")
