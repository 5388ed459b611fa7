"""The scripted oracle's collision-aware grasp: footprints, plan-view gaps and the choice of grasp (pure numpy)."""

import numpy as np
import pytest

from ood_bench.benchmark.rotations import quat_to_matrix
from ood_bench.policies import make_policy
from ood_bench.policies.oracle import clearance
from ood_bench.sim import footprints

# the TCP at the start of an episode (robot-base frame), as PickEnv reports it
START_TCP = [0.4394, -0.2184, 0.9619, 0.1601, -0.6039, 0.7802, -0.0325]
TABLE_Z = 0.791  # the table top in the robot-base frame


def box(lo, hi) -> np.ndarray:
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], dtype=float)


def square(cx, cy, half):
    return np.array([[cx + sx * half, cy + sy * half] for sx in (-1, 1) for sy in (-1, 1)])


# a two-finger gripper in the TCP frame (z along the approach, y the closing direction): fingers 7-11 cm out, palm above
GRIPPER = footprints.padded([box((-0.03, 0.07, -0.08), (0.02, 0.11, -0.03)), box((-0.03, -0.11, -0.08), (0.02, -0.07, -0.03)),
                             box((-0.045, -0.05, -0.16), (0.035, 0.05, -0.087))])


def cylinder(xy, radius, height, bottom=TABLE_Z):
    angle = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    ring = np.stack([xy[0] + radius * np.cos(angle), xy[1] + radius * np.sin(angle)], axis=1)
    return np.concatenate([np.c_[ring, np.full(48, bottom)], np.c_[ring, np.full(48, bottom + height)]])


def state(target_xy, obstacles=()):
    """A privileged state: a standing can (r 3.4 cm, 10 cm tall) at ``target_xy`` and ``obstacles`` (xy, radius,
    height), each as PickEnv describes objects."""
    target = cylinder(target_xy, 0.034, 0.10)
    shapes = [footprints.footprint(cylinder(xy, r, h)) for xy, r, h in obstacles]
    return dict(
        tcp_pose_at_base=np.array(START_TCP), target_half_extents=np.array([0.034, 0.034, 0.05]),
        target_pose_at_base=np.array([target_xy[0], target_xy[1], TABLE_Z + 0.05, 1.0, 0, 0, 0]),
        target_pose=np.array([0, 0, 0.92, 1.0, 0, 0, 0]), target_height_after_settle=0.92,
        finger_qpos=np.zeros(2), open_gripper_hulls_at_tcp=GRIPPER,
        target_footprint_at_base=footprints.footprint(target)[0], target_z_range_at_base=footprints.footprint(target)[1],
        obstacle_footprints_at_base=np.array([f for f, _ in shapes]).reshape(-1, footprints.FOOTPRINT_SIDES, 2),
        obstacle_z_ranges_at_base=np.array([z for _, z in shapes]).reshape(-1, 2))


def planned(s):
    policy = make_policy("scripted")
    policy.reset("pick tomato soup can")
    policy.act(dict(state=s, step=0))
    return policy


def test_footprint_circumscribes_the_points():
    vertices, z = footprints.footprint(cylinder((0.3, -0.1), 0.05, 0.12))
    radius = np.linalg.norm(vertices - [0.3, -0.1], axis=1)
    assert vertices.shape == (footprints.FOOTPRINT_SIDES, 2) and np.all(radius >= 0.05 - 1e-9) and np.all(radius < 0.0511)
    np.testing.assert_allclose(z, [TABLE_Z, TABLE_Z + 0.12])
    corners, _ = footprints.footprint(box((-0.02, -0.01, 0), (0.02, 0.01, 0.1)))
    assert {tuple(np.round(c, 9)) for c in corners} == {(0.02, 0.01), (-0.02, 0.01), (-0.02, -0.01), (0.02, -0.01)}


def test_an_objects_footprint_is_recomputed_only_when_a_pose_changes():
    points = cylinder((0.0, 0.0), 0.03, 0.1, bottom=0.0)
    objects = footprints.ObjectFootprints({"can": points})
    to_base, at = np.eye(4), np.eye(4)
    at[:3, 3] = [0.4, -0.1, 0.8]
    first = objects.at("can", to_base, at)
    assert objects.at("can", to_base, at) is first  # the same physics state: kept
    moved = at.copy()
    moved[0, 3] += 0.01
    again = objects.at("can", to_base, moved)
    fresh = footprints.footprint(footprints.transform(to_base @ moved, points))
    np.testing.assert_array_equal(again[0], fresh[0])
    np.testing.assert_allclose(again[0], first[0] + [0.01, 0.0], atol=1e-12)


def test_gap_is_the_signed_plan_view_distance():
    a = clearance.object_body(square(0, 0, 0.01), [0, 0.1])
    assert clearance.gap(a, clearance.object_body(square(0.05, 0, 0.01), [0, 0.1])) == pytest.approx(0.03)
    assert clearance.gap(a, clearance.object_body(square(0.05, 0.05, 0.01), [0, 0.1])) == pytest.approx(np.hypot(0.03, 0.03))
    assert clearance.gap(a, clearance.object_body(square(0.015, 0, 0.01), [0, 0.1])) == pytest.approx(-0.005)


def test_extent_along_a_direction():
    rectangle = np.array([[0.47, 0.09], [0.53, 0.09], [0.53, 0.11], [0.47, 0.11]])  # 6 x 2 cm
    half, middle = clearance.extent_along(rectangle, [1, 0])
    assert (half, middle) == (pytest.approx(0.03), pytest.approx(0.5))
    assert clearance.extent_along(rectangle, [0, 2])[0] == pytest.approx(0.01)


def test_the_fingers_close_across_the_targets_narrowest_side_and_meet_it_midway():
    oval = np.array([[0.55 + 0.05 * np.cos(a), 0.03 * np.sin(a), TABLE_Z] for a in np.linspace(0, 2 * np.pi, 32)])
    centred, shifted = state((0.55, 0.0)), state((0.55, 0.0))
    centred["target_footprint_at_base"] = footprints.footprint(oval)[0]
    shifted["target_footprint_at_base"] = footprints.footprint(oval)[0] + [0.0, 0.02]  # the pose's centre is off
    policy, other = planned(centred), planned(shifted)
    closing = policy.goal_rotation[:2, 1] / np.linalg.norm(policy.goal_rotation[:2, 1])
    assert abs(closing[1]) > np.cos(np.deg2rad(25))  # across the oval's 6 cm side (base y), not its 10 cm one
    assert clearance.extent_along(centred["target_footprint_at_base"], closing)[0] <= 0.0305 + policy.settings.width_tie_m
    assert np.allclose(other.goal_rotation, policy.goal_rotation)
    assert (other.grasp_point - policy.grasp_point)[:2] @ closing == pytest.approx(0.02 * closing[1], abs=1e-6)


def test_a_gripper_body_is_cut_at_an_obstacles_top():
    slanted = box((0, 0, 0), (0.1, 0.01, 0.1))
    slanted[:, 0] += slanted[:, 2]  # leans over +x as it rises
    body = clearance.body_from_points(slanted)
    low = clearance.object_body(square(0.19, 0.005, 0.02), [0, 0.05])  # a neighbour 5 cm tall, under the top part
    assert clearance.gap(body, low) == pytest.approx(-0.025)  # overlapping: 2.5 cm in y
    assert clearance.clearance([body], [low]) == pytest.approx(0.02)  # the part below 5 cm ends at x = 0.15
    assert clearance.clearance([body], [low], vertical_margin=0.01) == pytest.approx(0.01)
    assert clearance.clearance([body], [clearance.object_body(square(0.19, 0, 0.02), [0.2, 0.3])]) == np.inf


def test_without_neighbours_the_gripper_closes_with_the_smallest_turn():
    policy = planned(state((0.55, 0.0)))
    assert policy.grasp_gap == np.inf and policy.grasp_shift == 0.0
    turn = policy._closing_angle(policy.goal_rotation) - policy._closing_angle(quat_to_matrix(START_TCP[3:]))
    assert abs(np.rad2deg(clearance_turn(turn))) < 15


def clearance_turn(angle):
    return (angle + np.pi / 2) % np.pi - np.pi / 2


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_neighbour_in_the_closing_path_turns_the_gripper_away(side):
    alone = planned(state((0.55, 0.0)))
    closing = alone.goal_rotation[:2, 1]  # the default closing direction, in plan view
    neighbour = np.array([0.55, 0.0]) + side * 0.10 * closing / np.linalg.norm(closing)
    s = state((0.55, 0.0), [(neighbour, 0.033, 0.123)])
    policy = planned(s)
    hulls = s["open_gripper_hulls_at_tcp"]
    obstacles = clearance.objects_in(s)
    before = clearance.clearance(clearance.gripper_bodies(alone.grasp_point, alone.goal_rotation, hulls), obstacles)
    after = clearance.clearance(clearance.gripper_bodies(policy.grasp_point, policy.goal_rotation, hulls), obstacles)
    assert before < 0 and after >= policy.settings.grasp_clearance_m[0] and after == pytest.approx(policy.grasp_gap)
    new_closing = policy.goal_rotation[:2, 1] / np.linalg.norm(policy.goal_rotation[:2, 1])
    assert abs(new_closing @ closing / np.linalg.norm(closing)) < np.cos(np.deg2rad(45))


def test_the_yaw_lands_the_closing_direction_where_asked():
    policy = make_policy("scripted")
    tilted = quat_to_matrix(START_TCP[3:])
    current = policy._closing_angle(tilted)
    turns = np.deg2rad(np.arange(-90, 90, 7.5))
    for turn, yaw in zip(turns, policy._solve_yaws(tilted, current, turns)):
        landed = policy._closing_angle(policy._turned(tilted, yaw)) - current
        assert abs(clearance_turn(landed - turn)) < np.deg2rad(0.5), np.rad2deg([turn, yaw])


def test_the_approach_passes_above_a_tall_object_on_the_way():
    start = np.array(START_TCP[:3]) + [0, 0, 0.05]  # high enough to pass
    target = np.array([0.62, -0.05])
    on_the_way = start[:2] + 0.5 * (target - start[:2])
    s = state(tuple(target), [(on_the_way, 0.04, 0.176)])  # a sugar box's height, half way
    policy = planned(s)
    rotation = quat_to_matrix(START_TCP[3:])
    goal = policy.grasp_point + [0, 0, policy.settings.hover_m]
    raised = policy._pass_above(s, start, rotation, goal)
    assert raised[2] > goal[2] + 0.02 and np.allclose(raised[:2], goal[:2])
    sugar_box = clearance.objects_in(s, with_target=True)[1]
    for along in np.linspace(0, 1, 41):  # on the straight way, every gripper part that comes near it passes above it
        tcp = start + along * (raised - start)
        for part in clearance.gripper_bodies(tcp, rotation, GRIPPER):
            if clearance.gap(part, sugar_box) < policy.settings.pass_margin_m:
                assert part.bottom >= sugar_box.top + policy.settings.pass_height_m - 0.005
    alone = state(tuple(target))
    assert np.allclose(planned(alone)._pass_above(alone, start, rotation, goal), goal)


def test_a_gripper_too_low_to_pass_rises_before_it_moves_on():
    start = np.array(START_TCP[:3]) - [0, 0, 0.1]  # below the top of what stands on the way
    target = np.array([0.62, -0.05])
    s = state(tuple(target), [(start[:2] + 0.5 * (target - start[:2]), 0.04, 0.176)])
    policy = planned(s)
    goal = policy._pass_above(s, start, quat_to_matrix(START_TCP[3:]), policy.grasp_point + [0, 0, policy.settings.hover_m])
    assert goal[2] > start[2] + 0.05
    assert np.linalg.norm(goal[:2] - start[:2]) < 0.5 * np.linalg.norm(target - start[:2])


def test_where_the_arm_cannot_reach_the_pass_height_it_passes_lower():
    start = np.array(START_TCP[:3])
    target = np.array([0.66, -0.05])
    s = state(tuple(target), [(start[:2] + 0.5 * (target - start[:2]), 0.04, 0.176)])
    policy = make_policy("scripted")
    policy.reset("pick tomato soup can")
    first = policy.act(dict(state=s, step=0))
    assert first[2] > 0  # it asks to rise above what stands on the way
    for step in range(1, 4):  # the TCP does not move (out of reach): each stall lowers the pass
        policy.act(dict(state=s, step=step))
    assert policy.pass_relief == pytest.approx(3 * policy.settings.stall_hover_drop_m) and policy.hover_now == policy.settings.hover_m


def test_a_moved_body_is_the_body_built_where_it_was_moved_to():
    rng = np.random.default_rng(0)
    points = rng.normal(scale=0.03, size=(12, 3))
    offset = np.array([0.2, -0.1, 0.05])
    moved = clearance.moved(clearance.body_from_points(points), offset)
    built = clearance.body_from_points(points + offset)
    np.testing.assert_allclose(moved.support, built.support, atol=1e-12)
    assert (moved.bottom, moved.top) == pytest.approx((built.bottom, built.top))
    np.testing.assert_allclose(moved.points, built.points)
    cut = 0.05 + float(np.median(points[:, 2]))  # and the part below a height as well
    np.testing.assert_allclose(moved.below(cut).support, built.below(cut).support, atol=1e-12)


def test_the_heights_along_a_way_are_clear_height_at_each_point_to_the_bit():
    rng = np.random.default_rng(1)
    rotations = [quat_to_matrix(START_TCP[3:]), quat_to_matrix([0.0, 0.0, 1.0, 0.0])]
    at_origin = [clearance.gripper_bodies(np.zeros(3), r, GRIPPER) for r in rotations]
    objects = [clearance.object_body(*footprints.footprint(cylinder(xy, 0.03, h)))
               for xy, h in (((0.55, -0.05), 0.12), ((0.62, 0.02), 0.04), ((0.48, 0.08), 0.19))]
    z = 0.93
    way = [np.array([0.40, -0.20]) + s * np.array([0.25, 0.30]) for s in np.linspace(0, 1, 41)]
    way += [np.array(w) for w in rng.uniform([0.4, -0.1], [0.7, 0.1], size=(40, 2))]
    ignore = {(0, 1), (2, 0)}
    loop = np.array([max(clearance.clear_height([clearance.moved(b, (xy[0], xy[1], z)) for b in bodies], z, objects,
                                                0.02, 0.015, ignore) for bodies in at_origin) for xy in way])
    vectorised = clearance.heights_along(at_origin, way, z, objects, 0.02, 0.015, ignore)
    assert np.isfinite(loop).any() and np.isinf(loop).any()  # both kinds of point are on this way
    assert np.array_equal(loop, vectorised)
