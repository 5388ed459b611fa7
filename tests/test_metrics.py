"""SIMPLER's grasp / lift / success rules on constructed states."""

import numpy as np
import pytest

from ood_bench.sim.metrics import PickProgress, angle_between_deg, finger_side_grasps, is_grasped

OPEN = np.array([0.0, 1.0, 0.0])  # a finger's opening direction (+y of the link)


def test_angle_of_zero_vector_is_perpendicular():
    assert angle_between_deg([0, 0, 0], [1, 0, 0]) == pytest.approx(90.0)
    assert angle_between_deg([0, 2, 0], [0, 1, 0]) == pytest.approx(0.0, abs=1e-6)


def test_side_needs_impulse_pushing_the_finger_open():
    push = OPEN * 1e-3
    assert finger_side_grasps(push, np.zeros(3), OPEN, OPEN)
    assert finger_side_grasps(np.zeros(3), push, OPEN, OPEN)  # the tip alone holds
    assert not finger_side_grasps(-push, np.zeros(3), OPEN, OPEN)  # pulling: 180 degrees
    assert not finger_side_grasps(np.array([1e-3, 0, 0]), np.zeros(3), OPEN, OPEN)  # sideways: 90 > 80
    assert not finger_side_grasps(OPEN * 1e-7, np.zeros(3), OPEN, OPEN)  # below min impulse 1e-6
    tilted = np.array([np.sin(np.radians(79)), np.cos(np.radians(79)), 0]) * 1e-3
    assert finger_side_grasps(tilted, np.zeros(3), OPEN, OPEN)  # 79 degrees <= 80


def test_grasp_needs_both_sides():
    push = (OPEN * 1e-3, np.zeros(3))
    none = (np.zeros(3), np.zeros(3))
    dirs = {"left": (OPEN, OPEN), "right": (OPEN, OPEN)}
    assert is_grasped({"left": push, "right": push}, dirs)
    assert not is_grasped({"left": push, "right": none}, dirs)


def run(progress, steps):
    return [progress.update(*s) for s in steps]


def test_consecutive_grasp_after_five_steps_and_reset_on_release():
    p = PickProgress()
    infos = run(p, [(True, True, 0.0)] * 5)
    assert [i["consecutive_grasp"] for i in infos] == [False] * 4 + [True]
    assert not p.update(False, True, 0.0)["consecutive_grasp"]
    assert p.consecutive_grasp_ever and p.grasped_ever


def test_lift_needs_no_other_contact():
    p = PickProgress()
    infos = run(p, [(True, True, 0.05)] * 3)  # grasped and 5 cm up but still touching the table
    assert not any(i["lifted_object"] for i in infos)
    assert not infos[-1]["success"]
    assert p.update(True, False, 0.05)["lifted_object"]


def test_lift_is_sticky_while_grasped_and_cleared_on_release():
    p = PickProgress()
    assert p.update(True, False, 0.015)["lifted_object"]
    info = p.update(True, True, 0.015)  # touching something again: still lifted (sticky)
    assert info["lifted_object"] and info["success"]
    info = p.update(False, True, 0.0)
    assert not info["lifted_object"]


def test_lifted_significantly_for_five_steps_then_dropped_is_success():
    p = PickProgress()
    run(p, [(True, False, 0.03)] * 5)
    info = p.update(False, True, 0.0)  # dropped back on the table at the last step
    assert not info["lifted_object"]
    assert info["episode_stats"]["n_lift_significant"] == 5
    assert info["success"]


def test_four_significant_steps_then_dropped_is_failure():
    p = PickProgress()
    run(p, [(True, False, 0.03)] * 4)
    assert not p.update(False, True, 0.0)["success"]


def test_lift_between_one_and_two_cm_is_not_significant():
    p = PickProgress()
    infos = run(p, [(True, False, 0.015)] * 6)
    assert all(i["lifted_object"] and not i["lifted_object_significantly"] for i in infos)
    assert p.n_lift_significant == 0


def test_initial_info_is_all_false():
    info = PickProgress().initial_info()
    assert not any(info[k] for k in ("is_grasped", "consecutive_grasp", "lifted_object", "success"))
