"""How close the open gripper comes to the objects on the table (pure numpy; the scripted oracle's).

Bodies are convex, in the robot-base frame (z up). An object is what ``PickEnv.privileged_state`` gives: a
plan-view footprint polygon (``*_footprint_at_base``) and [bottom, top] (``*_z_range_at_base``). The open gripper
is one body per convex collision shape, from its vertices in the TCP frame (``open_gripper_hulls_at_tcp``), placed
at any TCP pose. A body's footprint is held as its support function sampled in ``SUPPORT_DIRECTIONS`` horizontal
directions (how far it reaches in each), which makes the plan-view gap between two bodies one vectorised
maximum: the widest separation along any direction (negative: the depth they overlap by). A gripper body is
cut at an object's top before it is compared, so the palm above a low neighbour does not count as touching it.
``clearance`` scores a grasp pose by how far its gripper stays from every neighbour; ``clear_height`` says how
high the TCP must be for the gripper to pass above whatever lies under it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SUPPORT_DIRECTIONS = 64
_ANGLES = 2 * np.pi * np.arange(SUPPORT_DIRECTIONS) / SUPPORT_DIRECTIONS
NORMALS = np.stack([np.cos(_ANGLES), np.sin(_ANGLES)], axis=1)  # (K, 2)
_OPPOSITE = (np.arange(SUPPORT_DIRECTIONS) + SUPPORT_DIRECTIONS // 2) % SUPPORT_DIRECTIONS


@dataclass(frozen=True)
class Body:
    """A convex body: its plan-view support in each of ``NORMALS``, its height interval and, for a body that can
    be cut by height, its vertices."""

    support: np.ndarray  # (K,)
    bottom: float
    top: float
    points: np.ndarray | None = None  # (P, 3)

    def below(self, height: float) -> Body | None:
        """The part of the body below ``height`` (None where there is none)."""
        if self.points is None or self.top <= height:
            return self
        if self.bottom >= height:
            return None
        z = self.points[:, 2]
        low, high = self.points[z <= height], self.points[z > height]
        # the cut face's corners lie on segments between a vertex above and one below
        t = (height - high[:, None, 2]) / (low[None, :, 2] - high[:, None, 2])
        cut = high[:, None, :2] + t[..., None] * (low[None, :, :2] - high[:, None, :2])
        return Body(support_of(np.concatenate([low[:, :2], cut.reshape(-1, 2)])), self.bottom, height)


def support_of(points_2d: np.ndarray) -> np.ndarray:
    return (np.asarray(points_2d, dtype=np.float64) @ NORMALS.T).max(axis=0)


def body_from_points(points: np.ndarray) -> Body:
    """The convex body of 3-D points (P, 3)."""
    points = np.asarray(points, dtype=np.float64)
    return Body(support_of(points[:, :2]), float(points[:, 2].min()), float(points[:, 2].max()), points)


def object_body(footprint, z_range) -> Body:
    """An object's body from its footprint polygon (M, 2) and [bottom, top]."""
    return Body(support_of(footprint), float(z_range[0]), float(z_range[1]))


def gripper_bodies(tcp_position, tcp_rotation: np.ndarray, hulls_at_tcp) -> list[Body]:
    """The gripper's bodies (each shape's vertices, S x M x 3 in the TCP frame) with the TCP at this pose."""
    position = np.asarray(tcp_position, dtype=np.float64)
    return [body_from_points(position + np.asarray(hull, dtype=np.float64) @ tcp_rotation.T) for hull in hulls_at_tcp]


def moved(body: Body, offset) -> Body:
    """``body`` translated by ``offset`` (x, y, z): its support grows by the offset along each direction."""
    offset = np.asarray(offset, dtype=np.float64)
    points = None if body.points is None else body.points + offset
    return Body(body.support + NORMALS @ offset[:2], body.bottom + offset[2], body.top + offset[2], points)


def objects_in(state: dict, with_target: bool = False) -> list[Body]:
    """The objects on the table but the target (the target first, too, ``with_target``) of a privileged state."""
    footprints = list(np.asarray(state.get("obstacle_footprints_at_base", np.zeros((0, 1, 2))), dtype=np.float64))
    z_ranges = list(np.asarray(state.get("obstacle_z_ranges_at_base", np.zeros((0, 2))), dtype=np.float64))
    if with_target and "target_footprint_at_base" in state:
        footprints.insert(0, np.asarray(state["target_footprint_at_base"], dtype=np.float64))
        z_ranges.insert(0, np.asarray(state["target_z_range_at_base"], dtype=np.float64))
    return [object_body(f, z) for f, z in zip(footprints, z_ranges)]


def extent_along(footprint, direction) -> tuple[float, float]:
    """(half the width of a footprint polygon along a horizontal ``direction``, where its middle lies along it)."""
    u = np.asarray(direction, dtype=np.float64)[:2]
    along = np.asarray(footprint, dtype=np.float64) @ (u / np.linalg.norm(u))
    return float(along.max() - along.min()) / 2, float(along.max() + along.min()) / 2


def gap(a: Body, b: Body) -> float:
    """Signed plan-view distance between two bodies' footprints: apart by this much, or overlapping by minus it."""
    return float(np.max(-a.support - b.support[_OPPOSITE]))


def clearance(gripper: list[Body], obstacles: list[Body], vertical_margin: float = 0.0) -> float:
    """The smallest plan-view gap between a gripper body and an obstacle, each gripper body cut at the obstacle's
    top (plus ``vertical_margin``); inf where no gripper body reaches down to any obstacle."""
    best = np.inf
    for o in obstacles:
        for g in gripper:
            if g.bottom >= o.top + vertical_margin or o.bottom >= g.top:
                continue
            d = gap(g, o)
            if d < best and g.top > o.top + vertical_margin:  # the part that reaches down may be farther away
                d = gap(g.below(o.top + vertical_margin), o)
            best = min(best, d)
    return float(best)


def clear_height(gripper: list[Body], tcp_z: float, obstacles: list[Body], margin: float, vertical_margin: float,
                 ignore=()) -> float:
    """The lowest TCP height at which every gripper body lies ``vertical_margin`` above each obstacle whose footprint
    comes within ``margin`` of its own; ``-inf`` where none does. ``gripper`` is placed with the TCP at ``tcp_z``
    (only its footprints and heights relative to the TCP count); pairs (gripper index, obstacle index) in ``ignore``
    are left out."""
    need = -np.inf
    for i, g in enumerate(gripper):
        for j, o in enumerate(obstacles):
            if (i, j) in ignore or gap(g, o) >= margin:
                continue
            need = max(need, o.top + vertical_margin - (g.bottom - tcp_z))
    return float(need)


def heights_along(at_origin: list[list[Body]], way, z: float, objects: list[Body], margin: float,
                  vertical_margin: float, ignore=()) -> np.ndarray:
    """``clear_height`` at every plan-view point of ``way`` (TCP height ``z``), the most over the gripper's
    rotations (``at_origin``: each rotation's bodies with the TCP at the origin), in one array operation. Each body
    is moved to each point (a move only shifts its support: ``moved``) with the same arithmetic as
    ``clear_height(moved(...))``, so the heights are equal to the bit."""
    bodies = [b for rotation in at_origin for b in rotation]
    per_rotation = len(at_origin[0])
    support = np.stack([b.support for b in bodies])  # (B, K)
    moved_bottom = np.array([b.bottom for b in bodies]) + np.float64(z)  # (B,)
    shift = np.stack([NORMALS @ np.asarray((xy[0], xy[1], z), dtype=np.float64)[:2] for xy in way])  # (W, K)
    opposite = np.stack([o.support[_OPPOSITE] for o in objects])  # (J, K)
    gaps = np.max(-(support[None] + shift[:, None])[:, :, None, :] - opposite[None, None], axis=-1)  # (W, B, J)
    tops = np.array([o.top for o in objects])
    need = (tops[None, :] + vertical_margin) - (moved_bottom[:, None] - z)  # (B, J)
    counted = np.ones((len(bodies), len(objects)), dtype=bool)
    for i, j in ignore:
        counted[i::per_rotation, j] = False  # the same body index in every rotation
    return np.where((gaps < margin) & counted[None], need[None], -np.inf).max(axis=(1, 2))


def pass_above(tcp_position, goal, rotations, hulls_at_tcp, objects: list[Body], grasp_position, grasp_rotation,
               margin: float, height: float, relief: float = 0.0) -> np.ndarray:
    """The goal of a move from ``tcp_position`` toward ``goal``, raised (or the way to it shortened) so that the
    gripper, in each of ``rotations``, passes ``height`` above every object it would otherwise sweep through
    (``height - relief`` where the arm cannot reach higher).

    The gripper is checked at points half a ``margin`` apart along the straight way in plan view, which gives
    the height the TCP needs at each (``clear_height``); a pair of gripper body and object that meets at the
    grasp pose itself (the palm above a tall target) does not count. Where the way ahead needs more height than
    the TCP has, it rises first and goes no farther than it can pass; otherwise the goal is the lowest whose
    straight way keeps above every needed height (so it descends as the gripper leaves what it passes over).
    """
    if not objects:
        return goal
    tcp_position = np.asarray(tcp_position, dtype=np.float64)
    goal = np.array(goal, dtype=np.float64)
    at_grasp = gripper_bodies(grasp_position, grasp_rotation, hulls_at_tcp)
    ignore = {(i, j) for i, g in enumerate(at_grasp) for j, o in enumerate(objects) if gap(g, o) < margin}
    z = float(tcp_position[2])
    steps = max(1, int(np.ceil(np.linalg.norm(goal[:2] - tcp_position[:2]) / (margin / 2))))
    along = np.linspace(0.0, 1.0, steps + 1)
    way = [tcp_position[:2] + s * (goal[:2] - tcp_position[:2]) for s in along]
    at_origin = [gripper_bodies(np.zeros(3), rotation, hulls_at_tcp) for rotation in rotations]
    heights = heights_along(at_origin, way, z, objects, margin, height, ignore) - relief
    blocked = np.nonzero(heights > z + height / 2)[0]  # points it cannot pass at its present height
    if blocked.size:  # rise first: go no farther than the last point it can pass at this height
        goal[:2] = way[max(int(blocked[0]) - 1, 0)]
        goal[2] = max(goal[2], heights.max())
    elif np.isfinite(heights[1:]).any():  # the lowest goal whose straight way keeps above each needed height
        goal[2] = max(goal[2], float(np.max(z + (heights[1:] - z) / along[1:])))
    return goal
