"""A robot-free contact probe: a heavy sphere pushes a lying coke can along its axis at its bottom face.

It isolates the friction between the can and the table from everything the robot adds (drives, armature,
the gripper's planner). ``tests/data/simpler_push.json`` holds the same push recorded in SIMPLER's env (its
note says how); the can's sideways displacement and the turn of its axis about the vertical say how the
engine's friction resists a push that is not through the can's centre. README "What is still different".
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import sapien

# the can's axis is its mesh y axis (the coke can model is authored lying)
CAN_AXIS = np.array([0.0, 1.0, 0.0])


def default_push_file() -> Path:
    return Path(__file__).resolve().parent.parent / "tests" / "data" / "simpler_push.json"


def load_push_reference(path: Path | str | None = None) -> dict:
    return json.loads(Path(path or default_push_file()).read_text())


def axis_yaw_deg(q) -> float:
    """Direction of the can's axis about world z (deg), from its pose quaternion (wxyz)."""
    axis = sapien.Pose(q=np.asarray(q, dtype=np.float64)).to_transformation_matrix()[:3, :3] @ CAN_AXIS
    return float(np.degrees(np.arctan2(axis[1], axis[0])))


def push_lying_can(env, reference: dict) -> dict:
    """For each of the reference's cases: reset ``env`` (a ``PickEnv``, which builds a fresh scene at every
    reset) with the vertical coke can at the reference's xy, add the sphere and push the can as SIMPLER's was
    pushed, the sphere offset (dy, dz) from the can's centre. Returns {case: {"displacement_mm": [x, y, z],
    "axis_yaw_deg": a}} as in the reference file."""
    from ood_bench.episode import coke_can_episode
    from ood_bench.sapien_handles import rigid_body

    spec = reference["pusher"]
    unwrapped = env.unwrapped
    velocity = np.array([-spec["speed_m_s"], 0.0, 0.0])
    dt = 1.0 / unwrapped.sim_freq
    results = {}
    for name, case in reference["cases"].items():
        env.reset(options={"episode": coke_can_episode("vertical", tuple(reference["xy"]))})
        can = rigid_body(unwrapped.target)
        start = np.array(can.entity.pose.p, dtype=np.float64)
        start_yaw = axis_yaw_deg(can.entity.pose.q)
        path_start = start + np.array([spec["start_gap_m"] + spec["radius_m"], *case["offset_m"]])
        builder = unwrapped.scene.create_actor_builder()
        builder.add_sphere_collision(radius=spec["radius_m"], density=spec["density"])
        builder.initial_pose = sapien.Pose(path_start)
        pusher = rigid_body(builder.build(name="push_probe_sphere"))
        for step in range(spec["physics_steps"]):  # as recorded: the pose set on the path, the velocity the push's
            pusher.entity.set_pose(sapien.Pose(path_start + velocity * step * dt))
            pusher.set_linear_velocity(velocity)
            pusher.set_angular_velocity(np.zeros(3))
            unwrapped.scene.px.step()
        end = np.array(can.entity.pose.p, dtype=np.float64)
        yaw = (axis_yaw_deg(can.entity.pose.q) - start_yaw + 180.0) % 360.0 - 180.0
        results[name] = dict(displacement_mm=(1000 * (end - start)).round(2).tolist(), axis_yaw_deg=round(yaw, 2))
    return results
