"""End-to-end checks of the scene: build, reset, render, step, as a user of the env would check them."""

import json
from pathlib import Path

import numpy as np
import pytest

from ood_bench.benchmark import catalogue, suites
from ood_bench.benchmark.episode import COKE_CAN_ORIENTATIONS, EpisodeSpec, PlacedObject, coke_can_episode
from ood_bench.sim.scene import TABLE_TOP_Z

pytestmark = pytest.mark.slow
PROBES = json.loads((Path(__file__).resolve().parent / "data" / "controller_probes.json").read_text())
SETTLE = {"horizontal": "opened_coke_can horizontal (lr_switch)", "vertical": "opened_coke_can vertical (laid_vertically)",
          "standing": "opened_coke_can standing (upright)"}


def segmentation(env, obs):
    return obs["sensor_data"]["overhead_camera"]["segmentation"][0, ..., 0].cpu().numpy()


@pytest.mark.parametrize("orientation", list(COKE_CAN_ORIENTATIONS))
def test_overlay_keeps_robot_and_object_and_replaces_the_table(env, orientation, output_dir):
    obs, _ = env.reset(options={"episode": coke_can_episode(orientation, (-0.235, 0.20))})
    rgb = env.overhead_rgb(obs)
    assert rgb.shape == (512, 640, 3) and rgb.dtype == np.uint8
    seg = segmentation(env, obs)
    target = np.isin(seg, env.target.per_scene_id.numpy())
    table = np.isin(seg, env.table.per_scene_id.numpy())
    robot = np.isin(seg, np.concatenate([link.per_scene_id.numpy() for link in env.agent.robot.get_links()]))
    assert target.sum() > 500 and table.sum() > 10000 and robot.sum() > 500
    overlay = env._overlay
    assert np.array_equal(rgb[table], overlay[table])  # table pixels are the real photo
    assert np.abs(rgb[target].astype(int) - overlay[target].astype(int)).mean() > 20  # the can is rendered
    assert np.abs(rgb[robot].astype(int) - overlay[robot].astype(int)).mean() > 20  # so is the robot
    from ood_bench.run.media import save_image

    save_image(output_dir / f"observation_coke_can_{orientation}.png", rgb)


@pytest.mark.parametrize("orientation", list(COKE_CAN_ORIENTATIONS))
def test_coke_can_settles_at_simplers_height(env, orientation):
    env.reset(options={"episode": coke_can_episode(orientation, (-0.2925, 0.31))})
    expected = PROBES["settled_object_height_above_table_top_m"][SETTLE[orientation]]
    assert env.target_height_after_settle - TABLE_TOP_Z == pytest.approx(expected, abs=1.5e-3)


def test_initial_tcp_pose_in_base_frame(env):
    env.reset(options={"episode": coke_can_episode("horizontal", (-0.235, 0.2))})
    tcp = env.agent.tcp_pose_at_base()
    np.testing.assert_allclose(tcp.p, [0.43938, -0.21842, 0.96187], atol=1e-3)
    q, ref = np.asarray(tcp.q), np.array([0.16012, -0.60385, 0.78017, -0.0325])
    assert abs(abs(np.dot(q, ref)) - 1) < 1e-5


def test_arm_joints_carry_their_drive_impedance_as_armature(env):
    from ood_bench.sim import robot
    from ood_bench.sim.handles import sapien_object

    env.reset(options={"episode": coke_can_episode("horizontal", (-0.235, 0.2))})
    dt = 1.0 / env.unwrapped.sim_freq
    armature = {joint.name: float(joint.get_armature()[0]) for joint in sapien_object(env.agent.robot).get_active_joints()}
    by_name = lambda name: next(value for full, value in armature.items() if full.endswith(name))  # noqa: E731
    for name, k, d in zip(robot.ARM_JOINTS, robot.ARM_STIFFNESS, robot.ARM_DAMPING):
        assert by_name(name) == pytest.approx(dt * (dt * k + d), rel=1e-5), name
    assert by_name("joint_wrist") == pytest.approx(0.537, abs=1e-3)  # 432.97 / 513^2 + 274.61 / 513
    for name in robot.GRIPPER_JOINTS:
        assert by_name(name) == pytest.approx(robot.FINGER_ARMATURE, rel=1e-5), name


def test_camera_matches_simpler(env):
    cam = env._sensors["overhead_camera"]
    params = env.get_sensor_params()["overhead_camera"]
    np.testing.assert_allclose(params["intrinsic_cv"][0].numpy(), [[425, 0, 320], [0, 425, 256], [0, 0, 1]], atol=1e-4)
    pose = cam.camera.global_pose
    np.testing.assert_allclose(np.ravel(pose.raw_pose.numpy())[:3], [0.2040, 0.2004, 1.2924], atol=2e-3)


def test_the_scene_geometry_the_layout_sampler_reads(env):
    from test_layouts import SCENE

    env.reset(options={"episode": suites.find_episode("single/pear/004").spec})
    geometry = env.scene_geometry()
    np.testing.assert_allclose(geometry.camera_xy, SCENE.camera_xy, atol=2e-4)
    np.testing.assert_allclose(geometry.gripper_start_xy, SCENE.gripper_start_xy, atol=2e-4)
    np.testing.assert_allclose(geometry.table_xy, SCENE.table_xy, atol=1e-9)


def test_same_spec_gives_the_same_episode(env):
    spec = EpisodeSpec(target=PlacedObject("tomato_soup_can", (-0.12, 0.42)), robot_texture="recolor_cabinet_visual_matching_1")
    poses = []
    for _ in range(2):
        env.reset(options={"episode": spec})
        for _ in range(2):
            env.step(np.array([0.02, 0.0, -0.01, 0.0, 0.0, 0.05, 0.3]))
        poses.append((env.settled_poses["tomato_soup_can"].copy(), env.agent.robot.get_qpos().numpy().copy()))
    np.testing.assert_allclose(poses[0][0], poses[1][0], atol=1e-6)
    np.testing.assert_allclose(poses[0][1], poses[1][1], atol=1e-6)


@pytest.mark.parametrize("target", catalogue.ood_targets())
def test_ood_targets_rest_in_their_canonical_pose(env, target):
    env.reset(options={"episode": EpisodeSpec(target=PlacedObject(target, (-0.235, 0.2)))})
    pose = env.settled_poses[target]
    # tilt = angle between the object's settled z axis and the world z axis
    w, x, y, z = pose[3:]
    z_axis_z = 1 - 2 * (x * x + y * y)
    assert np.degrees(np.arccos(np.clip(z_axis_z, -1, 1))) < 10
    assert pose[2] - TABLE_TOP_Z == pytest.approx(env.object_half_extents[target][2], abs=0.01)


def test_privileged_state_describes_the_objects_and_the_open_gripper(env):
    episode = suites.find_episode("distractor/pear/012")
    obs, _ = env.reset(options={"episode": episode.spec})
    state = env.privileged_state()
    base = env.agent.base_pose()
    n = len(episode.spec.distractors)
    assert state["obstacle_footprints_at_base"].shape == (n, 16, 2) and state["obstacle_z_ranges_at_base"].shape == (n, 2)
    assert not set(env.OBSTACLE_STATE) & set(obs["extra"])  # their size varies between episodes
    for actor, footprint, (bottom, top) in zip(env.distractor_actors, state["obstacle_footprints_at_base"],
                                               state["obstacle_z_ranges_at_base"]):
        centre = (base.inv() * actor.pose.sp).p
        half = env.object_half_extents[actor.name]
        reach = np.linalg.norm(footprint - centre[:2], axis=1)  # the polygon holds the object's outline, no more
        assert reach.min() >= 0.8 * min(half[0], half[2]) and reach.max() <= 1.1 * np.linalg.norm(half[:2])
        assert bottom == pytest.approx(TABLE_TOP_Z - base.p[2], abs=0.004) and top > bottom + 0.02
    hulls = state["open_gripper_hulls_at_tcp"]  # fingertips about 11 cm either side of the TCP, above it
    assert hulls.shape[0] == 9 and hulls[..., 1].max() == pytest.approx(0.107, abs=0.005)
    assert hulls[..., 1].min() == pytest.approx(-0.111, abs=0.005) and hulls[..., 2].max() < -0.02
    env.reset(options={"episode": suites.find_episode("single/pear/012").spec})
    assert env.privileged_state()["obstacle_footprints_at_base"].shape == (0, 16, 2)


def test_gym_make_from_another_project():
    import gymnasium as gym

    env = gym.make("ood_bench:OodBench-PickCokeCanVertical-v0")
    try:
        obs, info = env.reset(seed=0)
        assert env.unwrapped.episode.orientation == "vertical"
        obs, reward, terminated, truncated, info = env.step(np.zeros(7))
        assert set(info) >= {"is_grasped", "consecutive_grasp", "lifted_object", "lifted_object_significantly", "success"}
        assert gym.spec("OodBench-PickCokeCanVertical-v0").max_episode_steps == 80
    finally:
        env.close()


def test_a_state_only_env_renders_the_first_frame_on_demand(env):
    """Physics only (what the scripted oracle runs in) renders nothing by itself, but a frame rendered on demand
    (``rollout.overhead_frame``: the first frame a run keeps) is the green-screened frame the image observation
    shows, and the physics is the same."""
    from ood_bench.run.rollout import overhead_frame
    from ood_bench.sim.env import PickEnv

    episode = suites.find_episode("distractor/pear/004")
    obs, _ = env.reset(options={"episode": episode.spec})
    action = np.array([0.02, 0.01, -0.02, 0.0, 0.0, 0.05, 0.5])
    rendered = env.step(action)[0]
    state_env = PickEnv(obs_mode="state_dict")
    try:
        state_obs, _ = state_env.reset(options={"episode": episode.spec})
        assert "sensor_data" not in state_obs
        frame = overhead_frame(state_env, state_obs)
        assert frame.shape == (512, 640, 3) and frame.dtype == np.uint8
        np.testing.assert_array_equal(frame, overhead_frame(env, obs))
        state_obs = state_env.step(action)[0]
        np.testing.assert_array_equal(state_obs["extra"]["tcp_pose_at_base"].numpy(),
                                      rendered["extra"]["tcp_pose_at_base"].numpy())
        np.testing.assert_array_equal(state_obs["agent"]["qpos"].numpy(), rendered["agent"]["qpos"].numpy())
    finally:
        state_env.close()
