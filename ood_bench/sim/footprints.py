"""Where the bodies of a scene are, as the scripted oracle's privileged state describes them (robot-base frame, z up).

An object is described by its plan-view footprint (the polygon that the support lines of its collision hulls in
``FOOTPRINT_SIDES`` evenly spaced horizontal directions enclose: a circumscribed polygon, a fixed number of vertices
whatever the mesh) and the heights of its lowest and highest collision vertex. The gripper is described by the
vertices of each of its links' convex collision shapes in the TCP frame, so that a planner can place it at poses
it has not reached yet.
"""

from __future__ import annotations

import numpy as np

FOOTPRINT_SIDES = 16  # sides of an object's footprint polygon


def collision_points(component) -> np.ndarray:
    """Vertices (P, 3) of a rigid body's convex collision shapes in its entity's frame."""
    return np.concatenate([shape_points(shape) for shape in component.collision_shapes])


def shape_points(shape) -> np.ndarray:
    """Vertices (P, 3) of one convex collision shape in its body's frame."""
    local = shape.local_pose.to_transformation_matrix()
    vertices = np.asarray(shape.vertices, dtype=np.float64) * np.asarray(shape.scale, dtype=np.float64)
    return vertices @ local[:3, :3].T + local[:3, 3]


def transform(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def footprint(points: np.ndarray, directions: int = FOOTPRINT_SIDES) -> tuple[np.ndarray, np.ndarray]:
    """(counter-clockwise polygon (directions, 2), [bottom, top]) of points (P, 3)."""
    angles = 2 * np.pi * np.arange(directions) / directions
    normals = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    support = (points[:, :2] @ normals.T).max(axis=0)  # each side's distance from the origin
    # a vertex where the support lines of two neighbouring directions meet
    half = np.pi / directions
    mid = np.stack([np.cos(angles + half), np.sin(angles + half)], axis=1)
    following = np.roll(support, -1)
    radius = (support + following) / (2 * np.cos(half))
    along = (following - support) / (2 * np.sin(half))
    tangent = np.stack([-mid[:, 1], mid[:, 0]], axis=1)
    vertices = mid * radius[:, None] + tangent * along[:, None]
    return vertices, np.array([points[:, 2].min(), points[:, 2].max()])


class ObjectFootprints:
    """Each object's footprint in a frame, from its collision vertices (``points``: name -> (P, 3) in its own
    frame), kept while neither pose changes: the policy's state and the observation ask at the same physics state."""

    def __init__(self, points: dict[str, np.ndarray]):
        self.points = points
        self._kept = {}  # name -> (the two poses' bytes, footprint)

    def at(self, name: str, to_frame: np.ndarray, to_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The footprint of ``name`` posed at ``to_world`` (4 x 4), in the frame that ``to_frame`` maps world into."""
        poses = to_frame.tobytes() + to_world.tobytes()
        kept = self._kept.get(name)
        if kept is None or kept[0] != poses:
            kept = self._kept[name] = (poses, footprint(transform(to_frame @ to_world, self.points[name])))
        return kept[1]


def padded(groups: list[np.ndarray]) -> np.ndarray:
    """Point groups of different sizes as one array (G, max size, 3), each padded with copies of its first point."""
    size = max(len(g) for g in groups)
    return np.stack([np.concatenate([g, np.repeat(g[:1], size - len(g), axis=0)]) for g in groups])


def hulls_in_frame(bodies, frame) -> np.ndarray:
    """Vertices of every convex collision shape of ``bodies`` (PhysX link components) in the frame of the pose
    ``frame``, now: (S, M, 3), padded."""
    to_frame = frame.inv().to_transformation_matrix()
    hulls = []
    for body in bodies:
        to_world = body.entity_pose.to_transformation_matrix()
        hulls += [transform(to_frame @ to_world, shape_points(shape)) for shape in body.collision_shapes]
    return padded(hulls)
