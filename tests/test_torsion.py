"""The fingers' torsional friction as SIMPLER's PhysX 4.1 applies it (ood_bench/sim/torsion.py)."""

import numpy as np
import pytest

from ood_bench.sim import torsion


def test_torsional_radius_is_physx_formula():
    assert torsion.torsional_radius(0.1, 0.1, 0.0) == pytest.approx(0.1)
    assert torsion.torsional_radius(0.1, 0.0, 0.004) == pytest.approx(np.sqrt(0.0004))
    assert torsion.torsional_radius(0.1, 0.01, -0.003) == pytest.approx(0.01)  # separated points: the minimum


def test_second_anchor_only_beyond_the_correlation_distance():
    assert torsion.single_anchor(np.zeros((1, 3)))
    close = np.array([[0.0, 0.0, 0.0], [0.012, 0.0, 0.0], [0.0, 0.02, 0.0]])
    assert torsion.single_anchor(close)
    far = np.array([[0.0, 0.0, 0.0], [0.026, 0.0, 0.0]])
    assert not torsion.single_anchor(far)


@pytest.mark.parametrize("normal", [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.3, -0.8, 0.52]])
def test_normal_frame_twists_about_the_normal(normal):
    n = np.asarray(normal) / np.linalg.norm(normal)
    m = torsion.normal_frame(np.asarray(normal) * 3.0, np.array([0.1, 0.2, 0.3])).to_transformation_matrix()
    assert np.allclose(m[:3, 0], n, atol=1e-6)
    assert np.allclose(m[:3, :3].T @ m[:3, :3], np.eye(3), atol=1e-6)
    assert np.linalg.det(m[:3, :3]) == pytest.approx(1.0, abs=1e-6)
    assert np.allclose(m[:3, 3], [0.1, 0.2, 0.3], atol=1e-6)


@pytest.mark.slow
def test_a_squeezed_can_gets_the_fingers_torsional_friction(monkeypatch):
    """Grasping a lying can, the fingers' contacts with it get twist drives bounded by mu N r (N s m per physics
    step), the finger shapes keep SIMPLER's radii for it and none for PhysX, and a drive that has lost its contact
    is released."""
    from ood_bench.benchmark.episode import coke_can_episode
    from ood_bench.sim.env import PickEnv
    from fidelity.closed_loop import read_state
    from fidelity.policy_family import GraspPolicy
    from ood_bench.sim import robot
    from ood_bench.sim.handles import rigid_body

    monkeypatch.setattr(robot, "FINGER_TORSION", True)
    env = PickEnv(obs_mode="none")
    try:
        env.reset(options={"episode": coke_can_episode("horizontal", (-0.235, 0.20))})
        agent = env.unwrapped.agent
        assert agent.finger_torsion is not None
        shapes = [s for link in agent.finger_torsion.fingers.values() for s in link.get_collision_shapes()]
        assert all(s.patch_radius == 0.0 and s.min_patch_radius == 0.0 for s in shapes)  # PhysX adds none itself
        assert sorted({round(r[1], 3) for r in agent.finger_torsion.radii.values()}) == [0.01, 0.1]  # SIMPLER's
        policy, state = GraspPolicy("exact"), read_state(env)
        for _ in range(60):
            env.step(policy.act(state))
            state = read_state(env)
            if policy.phase == "lift":
                break
        agent.finger_torsion.update()
        pressed = list(agent.finger_torsion._pressed())
        assert pressed, "the closed fingers press the can"
        for finger, body, normal, centre, bound in pressed:
            assert body is rigid_body(env.unwrapped.target)
            assert 0.0 < bound < 1.0  # mu N r per physics step: N s m
        keys = {(id(f), id(b)) for f, b, *_ in pressed}
        drives = agent.finger_torsion.drives
        assert keys == set(agent.finger_torsion.anchors) and keys <= set(drives)
        released = [d for k, d in drives.items() if k not in keys]
        assert all(d.get_drive_property_twist()[2] == 0.0 for d in released)
        for key in keys:  # a held contact: its twist drive is stiff (PhysX 4.1's bias) and bounded by mu N r
            stiffness, damping, limit, _ = drives[key].get_drive_property_twist()
            assert stiffness > 0.0 and damping > 0.0 and 0.0 < limit < 1.0
    finally:
        env.close()


@pytest.mark.parametrize("axis, angle", [([0, 0, 1], 0.3), ([1, 2, -0.5], 1e-3), ([0.2, -1, 0.1], 2.5)])
def test_rotation_vector_recovers_axis_and_angle(axis, angle):
    from scipy.spatial.transform import Rotation

    def wxyz(rotation):
        x, y, z, w = rotation.as_quat()
        return [w, x, y, z]

    v = np.asarray(axis, dtype=float) / np.linalg.norm(axis) * angle
    before = Rotation.from_rotvec([0.4, -0.2, 1.1])
    after = Rotation.from_rotvec(v) * before  # turned by v in the world frame
    assert np.allclose(torsion.rotation_vector(wxyz(after), wxyz(before)), v, atol=1e-9)
    assert np.allclose(torsion.rotation_vector(wxyz(before), wxyz(before)), 0.0)
    flipped = [-c for c in wxyz(after)]  # the same rotation
    assert np.allclose(torsion.rotation_vector(flipped, wxyz(before)), v, atol=1e-9)


@pytest.mark.slow
def test_off_by_default_the_fingers_keep_physx_radii():
    from ood_bench.benchmark.episode import coke_can_episode
    from ood_bench.sim import robot
    from ood_bench.sim.env import PickEnv
    from ood_bench.sim.handles import sapien_object

    assert robot.FINGER_TORSION is False
    env = PickEnv(obs_mode="none")
    try:
        env.reset(options={"episode": coke_can_episode("horizontal", (-0.235, 0.20))})
        agent = env.unwrapped.agent
        assert agent.finger_torsion is None
        radii = {round(s.min_patch_radius, 3) for link in sapien_object(agent.robot).get_links()
                 if "finger" in link.name for s in link.get_collision_shapes()}
        assert radii == {0.01, 0.1}
    finally:
        env.close()
