"""Replay recorded action sequences in SIMPLER's own env and keep the gripper's state at every step (numbers only).

Runs in an environment with SimplerEnv's ManiSkill2_real2sim (SAPIEN 2.2.2; ``MS2_REAL2SIM_ASSET_DIR`` set) and
imports only numpy code of this repository. For each episode of the request it resets SIMPLER's env as its recording
did (the coke can by orientation flag, an OOD target through SIMPLER's custom-object path) and replays the actions;
after every control step it keeps, per finger (left, right): the joint position, the velocity SAPIEN 2 reports (the
one SIMPLER's gripper controller plans the next step from), the drive's position and velocity targets, and the
normal impulse the object gives the finger's links over the step. ``python -m fidelity.squeeze record`` writes the
request and runs this:

    MS2_REAL2SIM_ASSET_DIR=... PYTHONPATH=. SIMPLER_PYTHON -m fidelity.simpler.gripper_states REQUEST.json OUT.json

``REQUEST.json``: ``{"asset_root": DIR, "model_json": FILE, "episodes": [{"name", "actions", "xy", and either
"orientation" (horizontal | vertical | standing) or "target" and "quat"}]}``, optionally ``"solver":
{"solver_iterations": N, "solver_velocity_iterations": M}``: SIMPLER's scenes built with those instead of its 25 and 1
(to measure how its engine's outcomes depend on them; SIMPLER's code is not changed, its env's scene-config hook is
wrapped in this process).
"""

from __future__ import annotations

import sys

import numpy as np

from fidelity.simpler import batch
from fidelity.simpler.closed_loop import ROBOT_INIT, make_env as coke_can_env, use_solver
from fidelity.simpler.ood_grasps import make_env as custom_object_env

SIDES = ("left", "right")


def _finger_joints(robot) -> list:
    joints = {j.name: j for j in robot.get_active_joints()}
    return [joints[f"joint_finger_{side}"] for side in SIDES]


def episode(env, request: dict) -> dict:
    """One replay; the gripper's state after every control step."""
    u = env.unwrapped
    obj_init = {"init_xy": list(request["xy"])}
    if "quat" in request:
        obj_init["init_rot_quat"] = list(request["quat"])
    env.reset(options={"obj_init_options": obj_init, "robot_init_options": ROBOT_INIT})
    obj, robot = u.obj, u.agent.robot
    joints = _finger_joints(robot)
    index = [robot.get_active_joints().index(j) for j in joints]
    impulse = np.zeros(2)
    step_hook = u.agent.before_simulation_step

    def read_contacts(*args, **kwargs):  # the previous substep's contacts, before each substep
        for contact in u._scene.get_contacts():
            if obj not in (contact.actor0, contact.actor1):
                continue
            other = contact.actor1 if contact.actor0 is obj else contact.actor0
            for k, side in enumerate(SIDES):
                if other.name.startswith("link_finger") and other.name.endswith(side):
                    impulse[k] += sum(float(np.linalg.norm(p.impulse)) for p in contact.points)
        return step_hook(*args, **kwargs)

    u.agent.before_simulation_step = read_contacts
    steps = []
    try:
        for action in request["actions"]:
            impulse[:] = 0.0
            _, _, _, _, info = env.step(np.asarray(action, dtype=np.float64))
            qpos, qvel = robot.get_qpos(), robot.get_qvel()
            steps.append(dict(
                q=[round(float(qpos[i]), 5) for i in index], v=[round(float(qvel[i]), 4) for i in index],
                target=[round(float(j.get_drive_target()), 5) for j in joints],
                velocity_target=[round(float(np.ravel(j.get_drive_velocity_target())[0]), 4) for j in joints],
                impulse=[round(float(x), 4) for x in impulse], grasped=bool(info["is_grasped"])))
    finally:
        u.agent.before_simulation_step = step_hook
    return dict(name=request["name"], steps=steps)


def main(argv=None) -> int:
    def make(item, request):
        if request.get("solver"):
            use_solver(request["solver"])
        if "orientation" in item:
            return coke_can_env(item["orientation"])
        return custom_object_env(item["target"], request["asset_root"], request["model_json"])

    return batch.run(sys.argv[1:] if argv is None else argv, __doc__,
                     key_of=lambda item: item.get("orientation") or item["target"], make_env=make, episode=episode,
                     describe=lambda item, _: f"{item['name']:<36}")


if __name__ == "__main__":
    sys.exit(main())
