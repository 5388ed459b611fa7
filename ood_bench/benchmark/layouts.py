"""Sampling distractor layouts for the OOD "distractor" setting (pure geometry; the generator checks by simulating).

A layout places 3 to 5 distractors around the target so that the target must be chosen by its name:
one on the gripper's way from its start to the target, one in front of the target as seen from the
overhead camera (partial occlusion), one visually similar object beside it where the catalogue has one
(a can next to the soup can, a fruit next to the pear, a bottle next to the mustard), and the rest
anywhere free on the table. At least one distractor is one of SIMPLER's own objects. Footprints are
circles of the object's largest horizontal half extent; no two overlap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotations import quat_multiply, quat_to_matrix

GAP = 0.01  # minimum clearance between footprints
# where footprints must lie: the table top less these margins (m) from its far (-x) and near (+x, the robot's)
# edges and its sides
TABLE_MARGINS = dict(far=0.06, near=0.01, sides=0.0075)


@dataclass(frozen=True)
class SceneGeometry:
    """What the sampler needs to know of the scene (world frame, m); the layout generator reads it off the env."""

    camera_xy: np.ndarray  # the overhead camera's position
    gripper_start_xy: np.ndarray  # the TCP's position at the episode start
    table_xy: tuple  # the table top's (x range, y range)

    @property
    def region(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(x range, y range) where footprints must lie."""
        (x0, x1), (y0, y1) = self.table_xy
        m = TABLE_MARGINS
        return (x0 + m["far"], x1 - m["near"]), (y0 + m["sides"], y1 - m["sides"])


@dataclass(frozen=True)
class Candidate:
    object_id: str
    radius: float
    kind: str
    simpler: bool
    height: float = 0.0
    rest_quat: tuple = (1.0, 0.0, 0.0, 0.0)


@dataclass
class Placement:
    object_id: str
    xy: np.ndarray
    yaw: float
    role: str  # path | occluder | similar | random
    rest_quat: tuple = (1.0, 0.0, 0.0, 0.0)

    def quat(self) -> tuple[float, float, float, float]:
        """The drop orientation: the object's resting pose turned by ``yaw`` about the vertical."""
        yaw = np.array([np.cos(self.yaw / 2), 0.0, 0.0, np.sin(self.yaw / 2)])
        return tuple(float(v) for v in quat_multiply(yaw, np.asarray(self.rest_quat, dtype=np.float64)))


def rested_extents(half_extents, rest_quat) -> tuple[float, float]:
    """(footprint radius, height) of a box with ``half_extents`` turned to ``rest_quat``."""
    ext = np.abs(quat_to_matrix(rest_quat)) @ np.asarray(half_extents, dtype=np.float64)
    return float(max(ext[0], ext[1])), float(2 * ext[2])


def inside_table(xy, radius, region) -> bool:
    (x0, x1), (y0, y1) = region
    return x0 + radius <= xy[0] <= x1 - radius and y0 + radius <= xy[1] <= y1 - radius


def overlaps(xy, radius, placed: list[tuple[np.ndarray, float]], gap: float = GAP) -> bool:
    return any(np.linalg.norm(np.asarray(xy) - p) < radius + r + gap for p, r in placed)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _proposals(rng: np.random.Generator, scene: SceneGeometry, target_xy: np.ndarray, target_radius: float):
    """Where each role's distractor may go (one random proposal a call), and the way from the gripper's start."""
    to_camera = _unit(scene.camera_xy - target_xy)
    side = np.array([-to_camera[1], to_camera[0]])
    to_gripper = scene.gripper_start_xy - target_xy

    def occluder_xy(c):  # just in front of the target, toward the camera
        d = target_radius + c.radius + rng.uniform(GAP + 0.002, 0.08)
        return target_xy + to_camera * d + side * rng.uniform(-0.04, 0.04)

    def path_xy(c):  # on the segment from the gripper's start to the target
        across = _unit([-to_gripper[1], to_gripper[0]])
        return target_xy + to_gripper * rng.uniform(0.35, 0.75) + across * rng.uniform(-0.03, 0.03)

    def similar_xy(c):  # beside the target, left or right as seen from the camera
        d = target_radius + c.radius + rng.uniform(0.02, 0.05)
        return target_xy + side * d * rng.choice([-1.0, 1.0]) - to_camera * rng.uniform(0.0, 0.03)

    def random_xy(c):
        (x0, x1), (y0, y1) = scene.region
        return np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])

    return occluder_xy, path_xy, similar_xy, random_xy, to_gripper


def sample_layout(rng: np.random.Generator, scene: SceneGeometry, target_xy, target_radius: float, target_kind: str,
                  pool: list[Candidate], n_range=(3, 5), max_tries: int = 200,
                  target_height: float = 0.0) -> list[Placement] | None:
    """One layout, or None if the sampler found no free spot for a role within ``max_tries``."""
    target_xy = np.asarray(target_xy, dtype=np.float64)
    n = int(rng.integers(n_range[0], n_range[1] + 1))
    placed: list[tuple[np.ndarray, float]] = [(target_xy, target_radius)]
    chosen: list[Placement] = []
    used: set[str] = set()

    def pick(filter_fn) -> Candidate | None:
        options = [c for c in pool if c.object_id not in used and filter_fn(c)]
        return options[int(rng.integers(len(options)))] if options else None

    def place(candidate: Candidate, propose, role: str) -> bool:
        for _ in range(max_tries):
            xy = propose(candidate)
            if inside_table(xy, candidate.radius, scene.region) and not overlaps(xy, candidate.radius, placed):
                placed.append((xy, candidate.radius))
                chosen.append(Placement(candidate.object_id, xy, float(rng.uniform(-np.pi, np.pi)), role,
                                        candidate.rest_quat))
                used.add(candidate.object_id)
                return True
        return False

    occluder_xy, path_xy, similar_xy, random_xy, to_gripper = _proposals(rng, scene, target_xy, target_radius)

    # an occluder must be about as tall as the target to hide part of it from the 45-degree camera
    occluder = pick(lambda c: c.radius <= 0.055 and c.height >= min(target_height + 0.02, 0.12))
    if occluder is None or not place(occluder, occluder_xy, "occluder"):
        return None
    # something on the gripper's way, unless the target sits right under the gripper's start
    if np.linalg.norm(to_gripper) > target_radius + 0.12:
        blocker = pick(lambda c: True)
        if blocker is None or not place(blocker, path_xy, "path"):
            return None
    similar = pick(lambda c: c.kind == target_kind)
    if similar is not None and similar.object_id not in used and len(chosen) < n:
        place(similar, similar_xy, "similar")
    while len(chosen) < n:
        need_simpler = not any(next(c for c in pool if c.object_id == p.object_id).simpler for p in chosen)
        last = len(chosen) == n - 1
        c = pick((lambda c: c.simpler) if (need_simpler and last) else (lambda c: True))
        if c is None or not place(c, random_xy, "random"):
            return None
    if not any(next(c for c in pool if c.object_id == p.object_id).simpler for p in chosen):
        return None
    return chosen
