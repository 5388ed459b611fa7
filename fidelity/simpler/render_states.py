"""SIMPLER's overhead frame of given states, with any meshes in the scene; run in an environment with SIMPLER's env.

This script drives a user's own install of SimplerEnv's ManiSkill2_real2sim (SAPIEN 2.2.2) with its assets
(``MS2_REAL2SIM_ASSET_DIR``); it imports nothing from ood-bench. It builds SIMPLER's visual-matching Google-robot
scene exactly as SimplerEnv evaluates it (``GraspSingleOpenedCokeCanInScene-v0``, ``dummy_tabletop`` with its top
at 0.870, the green screen ``google_coke_can_real_eval_1.png`` on the overhead camera), puts it into each state
(robot qpos by joint name, the poses of the listed meshes, each added as a kinematic actor so SIMPLER's overlay
keeps it as it keeps a distractor), and renders the overhead camera through SIMPLER's own observation pipeline.

    MS2_REAL2SIM_ASSET_DIR=... python fidelity/simpler/render_states.py STATES.json OUT.npz

``STATES.json``: ``{"frames": [{"robot_texture": "" | urdf_version, "qpos": {joint: rad}, "can_pose": [x, y, z,
qw, qx, qy, qz] or null, "meshes": [{"name", "visual", "scale", "pose": [x, y, z, qw, qx, qy, qz]}]}]}``; a frame
with no ``can_pose`` has SIMPLER's coke can moved out of sight. ``OUT.npz``: ``rgb`` (N x 512 x 640 x 3 uint8,
SIMPLER's frame), ``kept`` (N x 512 x 640 bool: the pixels SIMPLER's overlay keeps, robot and objects) and
``objects`` (the same, the added meshes' pixels).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import numpy as np

CONTROL_MODE = ("arm_pd_ee_delta_pose_align_interpolate_by_planner_"
                "gripper_pd_joint_target_delta_pos_interpolate_by_planner")
OVERLAY = "real_inpainting/google_coke_can_real_eval_1.png"
OUT_OF_SIGHT = [0.0, 0.0, -10.0, 1.0, 0.0, 0.0, 0.0]
# SimplerEnv's visual-matching robot placement (without it SIMPLER draws the base position at random)
ROBOT_INIT = {"init_xy": [0.35, 0.20], "init_rot_quat": [0, 0, 0, 1]}


def make_env(robot_texture: str):
    import gymnasium as gym
    import mani_skill2_real2sim.envs  # noqa: F401 - registers SIMPLER's envs

    overlay = Path(os.environ["MS2_REAL2SIM_ASSET_DIR"]) / OVERLAY
    return gym.make("GraspSingleOpenedCokeCanInScene-v0", obs_mode="rgbd", control_mode=CONTROL_MODE,
                    robot="google_robot_static", sim_freq=513, control_freq=3, scene_name="dummy_tabletop",
                    camera_cfgs={"add_segmentation": True}, rgb_overlay_path=str(overlay),
                    rgb_overlay_cameras=["overhead_camera"], urdf_version=robot_texture or "")


def lower_table_to_0870(env) -> None:
    """SIMPLER's ``dummy_tabletop`` box has its top at 0.882 (its code ignores ``scene_offset`` for it); the real
    coke-can scene's table, and every reference recording, is at 0.870. The static arena is moved down 12 mm once,
    before the first reset (a higher table would hide the lowest 12 mm of every object)."""
    import sapien.core as sapien

    arena = env.unwrapped.arena
    arena.set_pose(sapien.Pose(np.asarray(arena.pose.p) + np.array([0.0, 0.0, -0.012]), arena.pose.q))


def rgbd_wrapper(env):
    """SIMPLER's wrapper that turns the renderer's float colour into the uint8 ``rgb`` a policy receives."""
    while not hasattr(env, "observation") and hasattr(env, "env"):
        env = env.env
    return env


def set_pose(actor, pose7) -> None:
    import sapien.core as sapien

    actor.set_pose(sapien.Pose(p=pose7[:3], q=pose7[3:]))


def add_meshes(scene, meshes: list[dict]) -> list:
    actors = []
    for mesh in meshes:
        builder = scene.create_actor_builder()
        builder.add_visual_from_file(mesh["visual"], scale=[mesh["scale"]] * 3)
        actor = builder.build_kinematic(name=mesh["name"])
        set_pose(actor, mesh["pose"])
        actors.append(actor)
    return actors


def render(env, frame: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    base = env.unwrapped
    robot = base.agent.robot
    robot.set_qpos(np.array([frame["qpos"][j.name] for j in robot.get_active_joints()], dtype=np.float32))
    set_pose(base.obj, frame.get("can_pose") or OUT_OF_SIGHT)
    actors = add_meshes(base._scene, frame.get("meshes", []))
    obs = rgbd_wrapper(env).observation(base.get_obs())
    camera = obs["image"]["overhead_camera"]
    actor_seg = camera["Segmentation"][..., 1]
    kept_ids = [a.id for a in base.get_actors() if a.name not in ("ground", "goal_site", "", "arena")]
    kept_ids += [link.id for link in robot.get_links()]
    kept = np.isin(actor_seg, kept_ids)
    objects = np.isin(actor_seg, [a.id for a in actors])
    for actor in actors:
        base._scene.remove_actor(actor)
    return camera["rgb"].copy(), kept, objects


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    frames = json.loads(Path(argv[0]).read_text())["frames"]
    rgb, kept, objects, envs = [], [], [], {}
    for frame in frames:
        texture = frame.get("robot_texture") or ""
        if texture not in envs:
            envs[texture] = make_env(texture)
            lower_table_to_0870(envs[texture])
            envs[texture].reset(seed=0, options={"robot_init_options": ROBOT_INIT})
        image, mask, object_mask = render(envs[texture], frame)
        rgb.append(image)
        kept.append(mask)
        objects.append(object_mask)
    np.savez_compressed(argv[1], rgb=np.stack(rgb), kept=np.stack(kept), objects=np.stack(objects))
    for env in envs.values():
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
