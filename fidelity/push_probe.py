"""A robot-free contact probe: a heavy sphere pushes a lying coke can along its axis at its bottom face.

It isolates the friction between the can and the table from everything the robot adds (drives, armature,
the gripper's planner). ``tests/data/simpler_push.json`` holds the same push recorded in SIMPLER's env (its
note says how); the can's sideways displacement and the turn of its axis about the vertical say how the
engine's friction resists a push that is not through the can's centre (docs: fidelity, what is still different).

    .venv/bin/python -m fidelity.push_probe [--json]

prints, per case, the can's displacement and the turn of its axis, ours beside SIMPLER's.
"""

from __future__ import annotations

import argparse
import json
import sys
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
    from ood_bench.benchmark.episode import coke_can_episode
    from ood_bench.sim.handles import rigid_body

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
            if unwrapped.slide_friction is not None:  # what the env does before each of its physics steps
                unwrapped.slide_friction.update()
            unwrapped.scene.px.step()
        end = np.array(can.entity.pose.p, dtype=np.float64)
        yaw = (axis_yaw_deg(can.entity.pose.q) - start_yaw + 180.0) % 360.0 - 180.0
        results[name] = dict(displacement_mm=(1000 * (end - start)).round(2).tolist(), axis_yaw_deg=round(yaw, 2))
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    as_json = parser.parse_args(argv).json
    from ood_bench.sim.env import PickEnv

    reference = load_push_reference()
    env = PickEnv(obs_mode="state_dict")
    ours = push_lying_can(env, reference)
    env.close()
    rows = {name: {"ours": ours[name], "simpler": {k: case[k] for k in ("displacement_mm", "axis_yaw_deg")}}
            for name, case in reference["cases"].items()}
    if as_json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{'case':14s} {'ours: displacement mm':>26s} {'yaw deg':>8s}   {'SIMPLER: displacement mm':>26s} {'yaw deg':>8s}")
    for name, row in rows.items():
        o, r = row["ours"], row["simpler"]
        print(f"{name:14s} {str(o['displacement_mm']):>26s} {o['axis_yaw_deg']:8.2f}   "
              f"{str(r['displacement_mm']):>26s} {r['axis_yaw_deg']:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
