"""Every conversion step on hand-computed cases."""

import math

import numpy as np
import pytest

from ood_bench.benchmark.rotations import euler_xyz_to_axis_angle
from ood_bench.policies import conversions as c

# --- rotations -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "euler, rotvec",
    [
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ((0.3, 0.0, 0.0), (0.3, 0.0, 0.0)),  # a single axis: the angle itself
        ((0.0, -0.2, 0.0), (0.0, -0.2, 0.0)),
        ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),
        ((1e-9, 0.0, 0.0), (1e-9, 0.0, 0.0)),  # tiny angles keep their value
        ((math.pi, 0.0, 0.0), (math.pi, 0.0, 0.0)),  # angle pi
        ((0.0, 0.0, -math.pi), (0.0, 0.0, math.pi)),  # pi about -z is pi about +z: sign fixed
    ],
)
def test_euler_to_axis_angle_single_axis(euler, rotvec):
    np.testing.assert_allclose(euler_xyz_to_axis_angle(*euler), rotvec, atol=1e-12)


def test_euler_to_axis_angle_composition_is_extrinsic_xyz():
    # Rx(90) then Rz(90) about fixed axes maps x->y, y->z, z->x: 120 degrees about (1,1,1)/sqrt(3)
    rotvec = euler_xyz_to_axis_angle(math.pi / 2, 0.0, math.pi / 2)
    np.testing.assert_allclose(rotvec, np.full(3, (2 * math.pi / 3) / math.sqrt(3)), atol=1e-12)
    # the intrinsic order would give 120 degrees about (1,-1,1)/sqrt(3) instead, so this pins the order


def test_euler_to_axis_angle_pi_about_z_from_two_flips():
    # Ry(pi) @ Rx(pi) = Rz(pi)
    np.testing.assert_allclose(euler_xyz_to_axis_angle(math.pi, math.pi, 0.0), (0.0, 0.0, math.pi), atol=1e-9)


def _rotation_matrix(rotvec):
    angle = np.linalg.norm(rotvec)
    if angle == 0:
        return np.eye(3)
    k = np.asarray(rotvec) / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def _euler_matrix(roll, pitch, yaw):
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def test_euler_to_axis_angle_matches_matrices_on_random_angles():
    rng = np.random.default_rng(0)
    for roll, pitch, yaw in rng.uniform(-math.pi, math.pi, size=(200, 3)):
        rotvec = euler_xyz_to_axis_angle(roll, pitch, yaw)
        assert np.linalg.norm(rotvec) <= math.pi + 1e-12
        np.testing.assert_allclose(_rotation_matrix(rotvec), _euler_matrix(roll, pitch, yaw), atol=1e-9)


def test_euler_to_axis_angle_matches_transforms3d():
    euler = pytest.importorskip("transforms3d.euler")
    rng = np.random.default_rng(1)
    for roll, pitch, yaw in rng.uniform(-0.5, 0.5, size=(100, 3)):  # policy deltas are small
        axis, angle = euler.euler2axangle(roll, pitch, yaw)
        np.testing.assert_allclose(euler_xyz_to_axis_angle(roll, pitch, yaw), axis * angle, atol=1e-9)


def test_rt1_rotation_is_used_as_rotation_vector():
    np.testing.assert_allclose(c.rt1_axis_angle([0.1, -0.2, 0.3]), [0.1, -0.2, 0.3], atol=1e-15)
    # below 1e-6 SimplerEnv substitutes the axis (0, 1, 0)
    np.testing.assert_allclose(c.rt1_axis_angle([3e-7, 0.0, -4e-7]), [0.0, 5e-7, 0.0], atol=1e-20)
    np.testing.assert_array_equal(c.rt1_axis_angle([0.0, 0.0, 0.0]), [0.0, 0.0, 0.0])


# --- unnormalisation -------------------------------------------------------------------------

Q01 = [-0.1, -0.2, -0.3, -0.4, -0.5, -0.6, 0.0]
Q99 = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 1.0]
MASK = [True] * 6 + [False]


def test_bounds_q99_maps_minus_one_zero_one_to_q01_mid_q99():
    np.testing.assert_allclose(c.unnormalize_bounds_q99([-1.0] * 7, Q01, Q99, MASK)[:6], Q01[:6])
    np.testing.assert_allclose(c.unnormalize_bounds_q99([1.0] * 7, Q01, Q99, MASK)[:6], Q99[:6])
    np.testing.assert_allclose(c.unnormalize_bounds_q99([0.0] * 7, Q01, Q99, MASK)[:6], [0.0] * 6, atol=1e-15)


def test_bounds_q99_hand_case_and_unmasked_gripper_passes_through():
    normalized = [0.5, -0.5, 0.0, 0.25, 1.0, -1.0, 0.8]
    # 0.5*(a+1)*(q99-q01)+q01 per dim; the gripper (mask False) stays 0.8
    expected = [0.05, -0.1, 0.0, 0.1, 0.5, -0.6, 0.8]
    np.testing.assert_allclose(c.unnormalize_bounds_q99(normalized, Q01, Q99, MASK), expected, atol=1e-12)


def test_bounds_q99_without_mask_unnormalises_every_dim():
    np.testing.assert_allclose(c.unnormalize_bounds_q99([0.0] * 7, Q01, Q99)[6], 0.5)


def test_mean_std_on_all_seven_dims():
    mean = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
    std = [1.0, 2.0, 0.5, 0.1, 10.0, 1.0, 0.5]
    normalized = [1.0, -1.0, 2.0, 0.0, 0.1, -0.6, 0.6]
    expected = [1.1, -1.8, 1.3, 0.4, 1.5, 0.0, 1.0]
    np.testing.assert_allclose(c.unnormalize_mean_std(normalized, mean, std), expected, atol=1e-12)


# --- the gripper -----------------------------------------------------------------------------


def _run(gripper, opens):
    return [gripper.step(v) for v in opens]


def test_sticky_gripper_first_step_is_zero_and_small_changes_pass_through():
    # rel = previous - current: 0, then 0.3 (1.0->0.7), -0.2 (0.7->0.9), and exactly 0.5 is not > 0.5
    outputs = _run(c.StickyGripper(15), [1.0, 0.7, 0.9, 0.4])
    np.testing.assert_allclose(outputs, [0.0, 0.3, -0.2, 0.5], atol=1e-12)


def test_sticky_gripper_holds_a_close_for_num_repeat_steps():
    opens = [1.0, 1.0, 0.0] + [0.0] * 20
    outputs = _run(c.StickyGripper(15), opens)
    # the close (rel = +1) is triggered at step 2 and output 15 times: steps 2..16
    assert outputs[:2] == [0.0, 0.0]
    assert outputs[2:17] == [1.0] * 15
    assert outputs[17:] == [0.0] * 6


def test_sticky_gripper_ignores_changes_while_sticky_but_tracks_previous():
    g = c.StickyGripper(3)
    # step0 first (0); step1 close 1->0 triggers (+1, count 1); step2 reopen 0->1 ignored (+1, count 2);
    # step3 (+1, count 3, released); step4 previous was 1.0 (followed while sticky) -> rel 1-1 = 0
    # step5 1->0 triggers a new close
    assert _run(g, [1.0, 0.0, 1.0, 1.0, 1.0, 0.0]) == [0.0, 1.0, 1.0, 1.0, 0.0, 1.0]


def test_sticky_gripper_open_and_reset():
    g = c.StickyGripper(2)
    assert _run(g, [0.0, 1.0, 1.0, 1.0]) == [0.0, -1.0, -1.0, 0.0]  # an open is rel = -1
    _run(g, [0.0])  # 1 -> 0 would trigger a close ...
    g.reset()
    assert _run(g, [0.0, 0.0]) == [0.0, 0.0]  # ... but after reset the first step is 0 again


def test_sticky_gripper_with_one_repeat_is_plain_relative():
    assert _run(c.StickyGripper(1), [1.0, 0.0, 0.0, 1.0]) == [0.0, 1.0, 0.0, -1.0]


def test_deadband():
    assert c.deadband(0.009, 1e-2) == 0.0
    assert c.deadband(-0.009, 1e-2) == 0.0
    assert c.deadband(0.01, 1e-2) == 0.01
    assert c.deadband(-0.7, 1e-2) == -0.7


# --- history and ensemble --------------------------------------------------------------------


def test_frame_history_grows_to_horizon_with_float_mask():
    history = c.FrameHistory(2)
    frames = [np.full((4, 4, 3), i, dtype=np.uint8) for i in range(3)]
    stacked, mask = history.push(frames[0])
    assert stacked.shape == (1, 4, 4, 3) and mask.dtype == np.float64 and mask.tolist() == [1.0]
    history.push(frames[1])
    stacked, mask = history.push(frames[2])
    assert stacked.shape == (2, 4, 4, 3) and mask.tolist() == [1.0, 1.0]
    assert stacked[0, 0, 0, 0] == 1 and stacked[1, 0, 0, 0] == 2  # oldest first
    history.reset()
    assert history.push(frames[0])[0].shape[0] == 1


def _chunk(k, horizon=4, dim=7):
    # chunk k predicted at step k; its i-th action has every value 10*k + i
    return np.array([[10.0 * k + i] * dim for i in range(horizon)])


def test_ensemble_uniform_average_of_aligned_predictions():
    ensembler = c.ActionEnsembler(4, 0.0)
    got = [ensembler.add(_chunk(k))[0] for k in range(1, 6)]
    assert got[0] == 10.0  # chunk1[0]
    assert got[1] == pytest.approx((11 + 20) / 2)  # chunk1[1], chunk2[0]
    assert got[2] == pytest.approx((12 + 21 + 30) / 3)
    assert got[3] == pytest.approx((13 + 22 + 31 + 40) / 4)
    assert got[4] == pytest.approx((23 + 32 + 41 + 50) / 4)  # chunk1 has left the window


def test_ensemble_temperature_weights_older_predictions_more():
    ensembler = c.ActionEnsembler(2, math.log(2.0))  # weights [1, 1/2] -> [2/3, 1/3], oldest first
    ensembler.add(_chunk(1, horizon=2))
    assert ensembler.add(_chunk(2, horizon=2))[0] == pytest.approx(2 / 3 * 11 + 1 / 3 * 20)


def test_ensemble_reset_and_shape_check():
    ensembler = c.ActionEnsembler(4)
    ensembler.add(_chunk(1))
    ensembler.reset()
    assert ensembler.add(_chunk(2))[0] == 20.0
    with pytest.raises(ValueError):
        ensembler.add(np.zeros((3, 7)))


# --- images ----------------------------------------------------------------------------------


def _camera_frame():
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, size=(512, 640, 3), dtype=np.uint8)


@pytest.mark.parametrize(
    "resize, size, shape",
    [
        (c.resize_area, (224, 224), (224, 224, 3)),
        (c.resize_lanczos, (256, 256), (256, 256, 3)),
        (c.resize_with_pad, (320, 256), (256, 320, 3)),
    ],
)
def test_resize_shapes_and_dtype(resize, size, shape):
    out = resize(_camera_frame(), size)
    assert out.shape == shape and out.dtype == np.uint8


@pytest.mark.parametrize("resize", [c.resize_area, c.resize_lanczos, c.resize_with_pad])
def test_resize_keeps_a_constant_image_constant(resize):
    out = resize(np.full((512, 640, 3), 137, dtype=np.uint8))
    assert np.all(out == 137)


def test_resize_area_averages_blocks():
    # 448 -> 224 is an exact 2x: each output pixel is the mean of a 2x2 block (0, 4, 8, 12) = 6
    rows, cols = np.indices((448, 448))
    image = np.repeat((4 * (rows % 2) + 8 * (cols % 2)).astype(np.uint8)[..., None], 3, axis=2)
    assert np.all(c.resize_area(image, (224, 224)) == 6)


def test_resize_lanczos_reproduces_a_ramp_in_the_interior():
    # a symmetric, normalised kernel reproduces linear functions: shrinking a ramp x -> x by 3 gives
    # the value at each output pixel's centre, 3j + 1, away from the borders (kernel radius 9 px)
    ramp = np.tile(np.arange(240, dtype=np.uint8)[None, :, None], (30, 1, 3))
    out = c.resize_lanczos(ramp, (80, 10)).astype(int)
    expected = 3 * np.arange(80) + 1
    assert np.abs(out[:, 3:-3, 0] - expected[3:-3]).max() <= 1


def test_resize_lanczos_matches_tensorflow_lanczos3_on_a_step_edge():
    # tf.image.resize(step, (20, 20), method="lanczos3", antialias=True), rounded, as SimplerEnv's
    # Octo wrapper computes it (tensorflow 2.21): the kernel's negative lobes ring at the edge
    tf_row = [0, 0, 0, 0, 0, 0, 0, 1, 0, 12, 188, 203, 199, 200, 200, 200, 200, 200, 200, 200]
    step = np.zeros((60, 60, 3), dtype=np.uint8)
    step[:, 30:] = 200
    out = c.resize_lanczos(step, (20, 20)).astype(int)
    assert np.abs(out - np.array(tf_row)[None, :, None]).max() <= 1


def test_resize_with_pad_is_bilinear_with_truncation():
    # 2x downscale: the mean of each 2x2 block (0,1,1,1) = 0.75, truncated by tf.cast to 0
    block = np.array([[0, 1], [1, 1]], dtype=np.uint8)
    image = np.repeat(np.tile(block, (256, 320))[..., None], 3, axis=2)  # 512 x 640
    assert np.all(c.resize_with_pad(image, (320, 256)) == 0)
    # and a block of (2, 3, 3, 3) gives 2.75 -> 2
    assert np.all(c.resize_with_pad(image + 2, (320, 256)) == 2)


def test_resize_with_pad_pads_other_aspect_ratios():
    # 100x100 into 320x256: scaled to 256x256, centred with 32 zero columns each side
    out = c.resize_with_pad(np.full((100, 100, 3), 50, dtype=np.uint8), (320, 256))
    assert out.shape == (256, 320, 3)
    assert np.all(out[:, :32] == 0) and np.all(out[:, -32:] == 0)
    assert np.all(out[:, 32:-32] == 50)


def test_resize_rejects_non_uint8():
    with pytest.raises(ValueError):
        c.resize_area(np.zeros((512, 640, 3), dtype=np.float32))


# --- prompts and the action ------------------------------------------------------------------


def test_prompt_formats():
    assert c.format_prompt("pick coke can", "raw") == "pick coke can"
    assert (
        c.format_prompt("Pick Coke Can", "openvla_template")
        == "In: What action should the robot take to pick coke can?\nOut:"
    )
    with pytest.raises(ValueError, match="openvla_template"):
        c.format_prompt("pick coke can", "chat")


def test_assemble_action():
    action = c.assemble_action(np.float32([0.1, 0.2, 0.3]), [0.0, 0.0, 0.5], np.float32(1.0))
    assert action.dtype == np.float64 and action.shape == (7,)
    np.testing.assert_allclose(action, [0.1, 0.2, 0.3, 0.0, 0.0, 0.5, 1.0], rtol=1e-6)
    with pytest.raises(ValueError, match="non-finite"):
        c.assemble_action([0.0, np.nan, 0.0], [0.0, 0.0, 0.0], 0.0)
    with pytest.raises(ValueError):
        c.assemble_action([0.0, 0.0], [0.0, 0.0, 0.0], 0.0)
