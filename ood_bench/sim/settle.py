"""SIMPLER's settle procedure: objects dropped from 0.5 m above the table, tilt locked while they fall, then free.

SIMPLER drops every object with its rotations about x and y locked (distractors also held in x and y) and steps
the scene ``int(sim_freq * 0.5)`` times, frees them, steps the same again, and 1.5 s more while the target still
moves. PhysX applies a lock only to the velocities it integrates: inside the contact solve the body still turns
about a locked axis, so a hull that lands on one vertex off its centre of mass (the pear: 34 mm off) turns in the
solver, the table's friction pushes back on that turn, and when the turn is discarded its push stays as sideways
momentum. Ours slid the pear 31 mm during the locked phase where SIMPLER's (PhysX 4.1, whose lock code is the
same) rests 2 mm from its drop point. While locked, every body's inertia is therefore scaled by
``LOCKED_INERTIA_SCALE``: the solver then sees the body as hard to turn as the lock makes it, and the landings
match SIMPLER's (README, "What is matched to SIMPLER"). The inertia is restored before the free phase.
"""

from __future__ import annotations

import numpy as np
import sapien

from .handles import rigid_body

SETTLE_SECONDS = (0.5, 0.5)  # locked, then free
EXTRA_SETTLE_SECONDS = 1.5  # if the target still moves
STILL_LINEAR, STILL_ANGULAR = 1e-3, 1e-2
TARGET_LOCK = [False, False, False, True, True, False]  # x, y, z, rx, ry, rz: no tipping while it falls
DISTRACTOR_LOCK = [True, True, False, True, True, False]  # distractors fall straight down
LOCKED_INERTIA_SCALE = 1e4  # 1e3-1e6 give the same landings within 3.5 mm


def step_for(px_scene, sim_freq: float, seconds: float) -> None:
    for _ in range(int(sim_freq * seconds)):  # as SIMPLER: int(sim_freq * t) steps at this sim_freq
        px_scene.step()


def drop_and_settle(px_scene, sim_freq: float, placed, target) -> None:
    """``placed``: (actor, pose, locked axes) per object, the pose a ``sapien.Pose`` above the table."""
    bodies = [(actor, rigid_body(actor)) for actor, _, _ in placed]
    inertias = [np.array(body.inertia) for _, body in bodies]
    for (actor, pose, lock), (_, body), inertia in zip(placed, bodies, inertias):
        actor.set_pose(pose)
        actor.set_linear_velocity(np.zeros(3))
        actor.set_angular_velocity(np.zeros(3))
        actor.set_locked_motion_axes(lock)
        body.set_inertia((inertia * LOCKED_INERTIA_SCALE).tolist())
    step_for(px_scene, sim_freq, SETTLE_SECONDS[0])
    for (actor, body), inertia in zip(bodies, inertias):
        body.set_inertia(inertia.tolist())
        actor.set_locked_motion_axes([False] * 6)
        actor.set_pose(actor.pose.sp)  # wake the body, as SIMPLER does
        actor.set_linear_velocity(np.zeros(3))
        actor.set_angular_velocity(np.zeros(3))
    step_for(px_scene, sim_freq, SETTLE_SECONDS[1])
    if (np.linalg.norm(target.linear_velocity) > STILL_LINEAR
            or np.linalg.norm(target.angular_velocity) > STILL_ANGULAR):
        step_for(px_scene, sim_freq, EXTRA_SETTLE_SECONDS)


def pose_above_table(xy, z: float, quat) -> sapien.Pose:
    return sapien.Pose(p=[float(xy[0]), float(xy[1]), float(z)], q=[float(v) for v in quat])
