"""PhysX 4.1's friction across a slide (``ood_bench/sim/slide_friction.py``): the anchors, directions and bounds of
its ``t1`` rows, and end to end the drives that bring them back for a can sliding on the table."""

from __future__ import annotations

import numpy as np
import pytest

from ood_bench.sim.slide_friction import across_bounds, across_direction, friction_anchors

UP = np.array([0.0, 0.0, 1.0])


def test_close_points_get_one_anchor():
    points = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.01, 0.015, 0.0]])  # all within 25 mm of the first
    assert len(friction_anchors(points)) == 1


def test_a_second_anchor_moves_on_to_the_widest_pair():
    # PhysX 4.1's growPatches: the first point beyond the correlation distance, then any later point farther from
    # one anchor than the two lie apart replaces the other
    points = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.06, 0.0, 0.0], [0.01, 0.0, 0.0], [-0.02, 0.0, 0.0]])
    anchors = friction_anchors(points)
    assert len(anchors) == 2
    assert sorted(anchors[:, 0].round(3)) == [-0.02, 0.06]


def test_the_direction_across_a_slide():
    assert across_direction(UP, np.array([0.009, 0.0, 0.5])) is None  # within PhysX 4.1's 0.01 m/s, fixed axes
    across = across_direction(UP, np.array([-0.036, 0.0, 0.2]))  # the normal's component does not count
    np.testing.assert_allclose(across, [0.0, -1.0, 0.0], atol=1e-12)  # n x t0, t0 along -x
    assert abs(across @ UP) < 1e-12


def test_bounds_are_mu_n_per_anchor_and_the_anchors_lever_arms():
    centre, across = np.zeros(3), np.array([0.0, 1.0, 0.0])
    assert across_bounds(0.3, np.array([[0.01, 0.0, 0.0]]), centre, UP, across) == (0.3, 0.0)
    along, about = across_bounds(0.3, np.array([[0.048, 0.0, 0.0], [-0.048, 0.002, 0.0]]), centre, UP, across)
    assert along == pytest.approx(0.6)
    assert about == pytest.approx(0.3 * 2 * 0.048)  # each anchor's row across t1, at its arm about the normal


@pytest.fixture
def slide_friction_on(monkeypatch):
    from ood_bench.sim import env as env_module

    monkeypatch.setattr(env_module, "SLIDE_FRICTION", True)


def _env(**kwargs):
    from ood_bench.sim.env import PickEnv

    return PickEnv(obs_mode="state_dict", **kwargs)


@pytest.mark.slow
def test_a_sliding_can_gets_drives_across_its_slide_and_they_go_slack_at_rest(slide_friction_on):
    from ood_bench.benchmark.episode import coke_can_episode
    from ood_bench.sim.handles import rigid_body

    env = _env()
    try:
        env.reset(options={"episode": coke_can_episode("vertical", (-0.2, 0.15))})
        unwrapped = env.unwrapped
        friction = unwrapped.slide_friction
        assert friction is not None and not friction.drives  # at rest: nothing added
        can = rigid_body(unwrapped.target)
        can.set_linear_velocity([-0.3, 0.0, 0.0])  # slide it along its axis
        engaged = 0
        for _ in range(400):
            friction.update()
            engaged += bool(friction.engaged)
            unwrapped.scene.px.step()
        assert engaged > 10 and len(friction.drives) == 1  # the can on the table, while it slides
        drive = next(iter(friction.drives.values()))
        assert drive.parent is None  # to the world: it blocks no contact
        assert not friction.engaged and drive.get_drive_property_y()[2] == 0.0  # slack once the can rests
    finally:
        env.close()


@pytest.mark.slow
def test_the_pgs_solver_gets_no_drives(slide_friction_on):
    env = _env(sim_config=dict(scene_config=dict(enable_tgs=False)))
    try:
        env.reset()
        assert env.unwrapped.slide_friction is None  # PGS clamps each direction on its own already
    finally:
        env.close()


@pytest.mark.slow
def test_switched_off_nothing_is_added():
    env = _env()
    try:
        env.reset()
        assert env.unwrapped.slide_friction is None
    finally:
        env.close()


def test_the_emulation_is_off_by_default():
    from ood_bench.sim import env as env_module

    assert env_module.SLIDE_FRICTION is False  # measured, not yet the benchmark's physics (fidelity page, fix 8)
