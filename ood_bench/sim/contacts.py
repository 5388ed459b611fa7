"""The target's contacts as SIMPLER's metrics read them (GoogleRobot.check_grasp, GraspSingleInSceneEnv.evaluate).

From one physics step's PhysX contacts: the impulse each finger link (finger and tip, per side) receives from the
target, and whether the target touches anything but the robot (the lift only counts when it does not).
"""

from __future__ import annotations

import numpy as np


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
