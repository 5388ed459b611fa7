"""The fingers' torsional friction as SIMPLER's PhysX 4.1 applies it (ood_bench/sim/torsion.py)."""

import math

import numpy as np
import pytest
import sapien
from sapien import physx

from ood_bench.benchmark.rotations import quat_conjugate, quat_multiply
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
    """Grasping a lying can, each finger contact with it gets a twist spring to that finger, bounded by mu N r (N s
    m per physics step), hung from the finger's holder (a shapeless body that follows the finger), while the contact
    itself stays; the finger shapes keep SIMPLER's radii for it and none for PhysX; a spring whose contact ended is
    gone."""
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
        torsion_ = agent.finger_torsion
        assert torsion_ is not None
        shapes = [s for link in torsion_.fingers.values() for s in link.get_collision_shapes()]
        assert all(s.patch_radius == 0.0 and s.min_patch_radius == 0.0 for s in shapes)  # PhysX adds none itself
        assert sorted({round(r[1], 3) for r in torsion_.radii.values()}) == [0.01, 0.1]  # SIMPLER's
        frames = {link.name.split("link_finger")[-1]: torsion_.body_frames[id(link)]
                  for link in torsion_.fingers.values()}
        assert np.array_equal(frames["_left"], robot.SIMPLER_FINGER_BODY_FRAMES["link_finger_left"])  # SIMPLER's
        assert not np.allclose(frames["_tip_left"], frames["_left"])  # SAPIEN 3's
        assert all(q.dtype == np.float64 for q in frames.values())
        can = rigid_body(env.unwrapped.target)
        policy, state = GraspPolicy("exact"), read_state(env)
        start_z = float(state["obj_p"][2])
        for _ in range(60):
            env.step(policy.act(state))
            state = read_state(env)
            if policy.phase == "lift" and policy.phase_steps > 3:
                break
        assert state["obj_p"][2] > start_z + 0.01, "the can is lifted with the springs on"
        pressed = list(torsion_._pressed())
        assert pressed, "the closed fingers press the can"
        for finger, body, normal, centre, bound in pressed:
            assert body is can
            assert 0.0 < bound < 1.0  # mu N r per physics step: N s m
            assert np.dot(normal, (body.entity_pose * body.cmass_local_pose).p - centre) > 0.0  # into the can
        keys = {(id(f), id(b)) for f, b, *_ in pressed}
        assert keys <= set(torsion_.drives) and set(torsion_.drives) == set(torsion_.patches)
        for finger, body, *_ in pressed:
            drive = torsion_.drives[(id(finger), id(body))]
            holder = torsion_.holders[id(finger)]
            assert drive.parent is holder and drive.entity is body.entity
            assert not holder.get_collision_shapes()
            gap = finger.entity_pose.inv() * holder.entity_pose
            assert np.linalg.norm(gap.p) < 1e-4 and abs(float(gap.q[0])) > math.cos(0.005)  # it follows the finger
            stiffness, damping, limit, _ = drive.get_drive_property_twist()
            assert stiffness > 0.0 and damping > 0.0 and 0.0 < limit < 1.0
        env.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))  # open: the contacts end, and their springs go
        for _ in range(3):
            env.step(np.zeros(7))
        torsion_.update()
        assert not torsion_.drives
        # none joined to a finger is left on the can (a drive to the world is the table's friction, slide_friction.py)
        joined = [c for c in can.entity.components if isinstance(c, physx.PhysxDriveComponent) and c.parent is not None]
        assert not joined
    finally:
        env.close()


@pytest.mark.slow
def test_with_the_torsion_row_off_centre_grasps_fail_where_simplers_do(monkeypatch):
    """SIMPLER's env drops these off-centre grasps of the standing can (its torsion row spins the can out of the
    hand) and holds them without its torsional radius; ours holds each without the row and drops most with it."""
    from fidelity import closed_loop
    from ood_bench.sim import robot

    reference = [e for e in closed_loop.load_reference()["episodes"]
                 if e["policy"] == "across_3.5cm" and e["orientation"] == "standing"][:3]
    assert [e["success"] for e in reference] == [False, False, False]
    held = {}
    for on in (False, True):
        monkeypatch.setattr(robot, "FINGER_TORSION", on)
        held[on] = [e["success"] for e in closed_loop.run_here(reference)]
    assert held[False] == [True, True, True]
    assert held[True].count(False) >= 2


def _slide_into_a_wall(joined) -> tuple[float, float]:
    """A box sliding on the floor at 6 m/s without friction, the floor and a wall at x = 0.55 two shapes of one
    kinematic body, with ``joined(box, that body)`` applied once the box rests on the floor: its height 0.07 s later,
    short of the wall (on the floor 0.05), and where it ends up (x) after 2 s (at the wall 0.5)."""
    scene = sapien.Scene()
    scene.set_timestep(1 / 500)
    slippery = physx.PhysxMaterial(0.0, 0.0, 0.0)
    builder = scene.create_actor_builder()
    builder.add_box_collision(sapien.Pose([0.0, 0.0, -0.1]), half_size=[2.0, 2.0, 0.1], material=slippery)
    builder.add_box_collision(sapien.Pose([0.6, 0.0, 0.2]), half_size=[0.05, 1.0, 0.2], material=slippery)
    builder.set_physx_body_type("kinematic")
    ground = builder.build(name="floor_and_wall").find_component_by_type(physx.PhysxRigidDynamicComponent)
    builder = scene.create_actor_builder()
    builder.add_box_collision(half_size=[0.05] * 3, material=slippery)
    box_actor = builder.build(name="box")
    box_actor.set_pose(sapien.Pose([0.0, 0.0, 0.05]))
    box = box_actor.find_component_by_type(physx.PhysxRigidDynamicComponent)
    for _ in range(100):
        scene.step()
    joined(box, ground)
    box.set_linear_velocity([6.0, 0.0, 0.0])
    for _ in range(35):
        scene.step()
    height = float(box.entity_pose.p[2])
    for _ in range(965):
        scene.step()
    return height, float(box.entity_pose.p[0])


def _drive(box, parent):
    drive = physx.PhysxDriveComponent(box)
    box.entity.add_component(drive)
    drive.parent = parent


def test_a_joint_switches_off_new_contacts_and_a_spring_on_a_holder_does_not():
    """Why the springs hang from a holder: a PhysX joint between two bodies keeps the contact that touches when it
    is made (the box stays on the floor) but switches off a new one (it passes through the wall, another shape of
    the same body); joined to a holder of that body instead, the box stops at the wall."""
    height, x = _slide_into_a_wall(lambda box, ground: None)
    assert height == pytest.approx(0.05, abs=1e-3) and x < 0.51
    height, x = _slide_into_a_wall(lambda box, ground: _drive(box, ground))
    assert height == pytest.approx(0.05, abs=1e-3) and x > 2.0
    height, x = _slide_into_a_wall(lambda box, ground: _drive(box, torsion.make_holder(ground)))
    assert height == pytest.approx(0.05, abs=1e-3) and x < 0.51


def _about(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return (np.cos(angle / 2), *(np.sin(angle / 2) * axis))


def test_physx41_angle_is_half_the_twist_for_an_axis_aligned_normal_and_blind_to_its_sign():
    """PhysX 4.1's torsion angle: the finger (body 1) turned by 0.3 rad about +z from where the patch began gives
    atan(tan(0.15)) = 0.15 for the normal +z and the same for -z, so the row restores the twist for one and drives
    it on for the other."""
    identity = (1.0, 0.0, 0.0, 0.0)
    turned = _about([0, 0, 1], 0.3)
    assert torsion.physx41_torsion_angle(identity, turned, identity, [0, 0, 1]) == pytest.approx(0.15)
    assert torsion.physx41_torsion_angle(identity, turned, identity, [0, 0, -1]) == pytest.approx(0.15)
    assert torsion.physx41_torsion_angle(identity, identity, identity, [0, 0, 1]) == 0.0


def test_physx41_angle_keeps_the_patch_start_and_mixes_in_other_rotations():
    """The relative rotation when the patch began cancels; a turn about an axis across the normal, which is no
    twist, gives an angle once the finger's body frame is turned from the world's (the vector part is taken in the
    finger's body frame, the normal in the world's)."""
    q0 = _about([0.3, -1.0, 0.2], 0.7)
    start = _about([1.0, 0.5, 0.0], 1.1)
    rel = quat_multiply(quat_conjugate(q0), start)
    assert torsion.physx41_torsion_angle(q0, start, rel, [0.6, 0.0, 0.8]) == pytest.approx(0.0, abs=1e-12)
    identity = (1.0, 0.0, 0.0, 0.0)
    across = _about([1, 0, 0], 0.2)  # a turn about x, the normal z: no twist
    assert torsion.physx41_torsion_angle(identity, across, identity, [0, 0, 1]) == pytest.approx(0.0, abs=1e-12)
    frame = _about([0, 1, 0], np.pi / 2)  # the finger's body frame turned a quarter about y: its x is the world's -z
    turned = quat_multiply(across, frame)
    rel = quat_multiply(quat_conjugate(identity), frame)
    assert torsion.physx41_torsion_angle(identity, turned, rel, [0, 0, 1]) == pytest.approx(0.1, abs=1e-9)


def test_an_unturned_patch_reads_no_angle_from_float32_poses():
    """SAPIEN's poses are float32: the body rotations are taken in float64, so a patch whose bodies have not turned
    since it began reads an angle at rounding level (in float32 up to about 1e-7 rad, which moves closed-loop
    outcomes through the stiff twist spring)."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(200):
        q_body, q_finger, local = (np.asarray(_about(rng.normal(size=3), rng.uniform(0, np.pi)), dtype=np.float32)
                                   for _ in range(3))
        body, finger = torsion.body_rotation(q_body, local), torsion.body_rotation(q_finger, local)
        start = quat_multiply(quat_conjugate(body), finger)
        normal = rng.normal(size=3)
        worst = max(worst, abs(torsion.physx41_torsion_angle(body, finger, start, normal / np.linalg.norm(normal))))
    assert worst < 1e-12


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


def _spring_turn(fraction: float, dt: float = 1 / 513) -> float:
    """How far one physics step takes two free bodies towards a twist spring's target (a fraction of it): the
    emulation's spring, with its damping and the stiffness ``torsion.twist_stiffness`` gives ``fraction``, at the
    benchmark's 25 position and 1 velocity iterations."""
    scene = sapien.Scene()
    scene.set_timestep(dt)
    scene.physx_system.config.gravity = [0.0, 0.0, 0.0]
    bodies = []
    for x in (0.0, 0.2):
        builder = scene.create_actor_builder()
        builder.add_box_collision(half_size=[0.03, 0.03, 0.06], density=500.0)
        actor = builder.build(name=f"box{x}")
        actor.set_pose(sapien.Pose([x, 0.0, 1.0]))
        body = actor.find_component_by_type(physx.PhysxRigidDynamicComponent)
        body.set_solver_position_iterations(25)
        body.set_solver_velocity_iterations(1)
        bodies.append(body)
    parent, child = bodies
    drive = physx.PhysxDriveComponent(child)
    child.entity.add_component(drive)
    drive.parent = parent
    drive.set_pose_in_parent(sapien.Pose([0.1, 0.0, 0.0]))
    drive.set_pose_in_child(sapien.Pose([-0.1, 0.0, 0.0]))
    target = 0.01
    drive.set_drive_target(sapien.Pose(q=[math.cos(target / 2), math.sin(target / 2), 0.0, 0.0]))
    drive.set_drive_property_twist(torsion.twist_stiffness(dt, fraction), torsion.TWIST_DAMPING, force_limit=1e9)
    scene.step()
    w, x = (parent.entity_pose.inv() * child.entity_pose).q[:2]
    return 2.0 * math.atan2(float(x), float(w)) / target


def test_the_twist_spring_goes_about_two_thirds_of_the_way_in_a_step():
    """The spring's stiffness (``TWIST_SPRING_FRACTION``) takes two free bodies 68% of the way to its target in one
    physics step, the figure the docs give; PhysX 4.1's row, biased per substep, would reach it, as a spring with
    ``fraction`` 0.99 does (the docs' fidelity page, fix 7: that spring loses most of the closed-loop agreement)."""
    assert _spring_turn(torsion.TWIST_SPRING_FRACTION) == pytest.approx(0.68, abs=0.02)
    assert _spring_turn(0.99) == pytest.approx(1.0, abs=0.005)
