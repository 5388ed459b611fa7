"""Reading PhysX contacts: the target's as SIMPLER's metrics read them, and a contact as one friction patch.

From one physics step's PhysX contacts: the impulse each finger link (finger and tip, per side) receives from the
target, and whether the target touches anything but the robot (the lift only counts when it does not)
(GoogleRobot.check_grasp, GraspSingleInSceneEnv.evaluate); and a contact's normal impulse, points, normal and
combined friction, as the emulations of PhysX 4.1's friction rows read it (``torsion.py``, ``slide_friction.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Patch:
    """One contact (a shape pair) read as a single friction patch."""

    normal_impulse: float  # over the last physics step (N s)
    positions: np.ndarray  # the contact points (P x 3, world)
    centre: np.ndarray
    normal: np.ndarray  # unit, into the body the patch was read for
    static_friction: float  # the pair's combined: PhysX's default average of the two materials


def as_patch(contact, into) -> Patch | None:
    """``contact`` (a SAPIEN ``PhysxContact``) as a patch pressing on the body ``into``; ``None`` without points or
    normal impulse. The normal is the impulses' direction, turned into the body: a convex body's centre of mass
    lies on the inner side of every contact plane."""
    points = contact.points
    if not points:
        return None
    impulses = np.array([p.impulse for p in points], dtype=np.float64)
    normal_impulse = float(np.sqrt((impulses * impulses).sum(axis=1)).sum())
    if normal_impulse <= 0.0:
        return None
    positions = np.array([p.position for p in points], dtype=np.float64)
    centre = positions.mean(axis=0)
    normal = impulses.sum(axis=0)
    normal /= np.linalg.norm(normal)
    if np.dot(normal, (into.entity_pose * into.cmass_local_pose).p - centre) < 0.0:
        normal = -normal
    a, b = contact.shapes
    mu = 0.5 * (a.physical_material.static_friction + b.physical_material.static_friction)
    return Patch(normal_impulse, positions, centre, normal, mu)


def target_contacts(contacts, target, finger_bodies: dict, robot_body_ids: set) -> tuple[dict, bool]:
    """(``{side: [impulse on the finger, impulse on its tip]}``, the target touches a body that is not the robot's).

    ``finger_bodies[side]`` are the (finger, tip) PhysX bodies, ``robot_body_ids`` the ``id()`` of every robot body.
    """
    impulses = {side: [np.zeros(3), np.zeros(3)] for side in finger_bodies}
    finger_index = {id(b): (side, k) for side, pair in finger_bodies.items() for k, b in enumerate(pair)}
    touching_other = False
    for contact in contacts:
        b0, b1 = contact.bodies
        if b0 is not target and b1 is not target:
            continue
        other, sign = (b1, -1.0) if b0 is target else (b0, 1.0)  # impulse on `other` (SIMPLER's convention)
        total = np.sum([pt.impulse for pt in contact.points], axis=0) if contact.points else np.zeros(3)
        key = finger_index.get(id(other))
        if key is not None:
            impulses[key[0]][key[1]] = impulses[key[0]][key[1]] + sign * total
        elif id(other) not in robot_body_ids and np.linalg.norm(total) > 1e-6:
            touching_other = True
    return impulses, touching_other
