"""SIMPLER's torsional friction on the fingers' contacts: PhysX 4.1's torsion row, which PhysX 5.3 does not build.

SIMPLER gives its finger links a torsional patch radius (0.1 m; the nails 0.01 m). Both PhysX versions build a
torsional friction row only for a friction patch with a single anchor, and they pick anchors differently: PhysX 4.1
(SIMPLER's) adds a patch's second anchor only where its contact points lie more than the friction correlation
distance (0.025 m) apart, so every finger patch keeps one anchor and its torsion row; PhysX 5.3 adds the second
anchor at 0.1 um, so a finger patch here has two and none (docs: fidelity page, fix 7). Neither rule is a setting in
SAPIEN 3, so each finger contact with a free body that PhysX 4.1 would give one anchor gets PhysX 4.1's row back
here, as its TGS solver builds it for an articulation contact (``DyTGSContactPrep.cpp``):

- the row constrains the relative angular velocity about the contact normal ``n`` (from the finger, PhysX's body 1,
  into the object, body 0): ``(w_object - w_finger) . n``, driven to ``-0.8`` times its error per TGS substep (the
  physics step over the position iterations), its impulse per physics step bounded by ``mu N r`` (``N`` the
  patch's normal impulse, ``r`` PhysX's radius from the two shapes' radii and the penetration);
- its error is *not* the twist about ``n``: PhysX 4.1 keeps the bodies' relative rotation from when the patch began
  (``relativeQuat``), takes the rotation since then in the finger's body frame (``deltaQ``), multiplies its vector
  part component-wise with the world normal and takes ``atan(sum(dq_i n_i^2) / dq_w)``. That is the twist for an
  axis-aligned normal pointing along +x, +y or +z of both frames, and otherwise a mix of the relative rotation's
  components with the sign of none of them: for some normals the row turns the object *away* from the finger's
  twist, up to its bound. That is how SIMPLER's fingers spin and kick a standing can grasped off its centre (the
  can turns 36 degrees about its axis in the control step of the first touch, 66 by the next) where without the
  torsional radius SIMPLER's env holds it as this env did (docs: fidelity page, fix 7).

Here the row is a twist spring between the object and the finger link (a ``PhysxDriveComponent`` on the object):
its frames are re-based every physics step so that their twist is zero, and its target is PhysX 4.1's angle, so the
spring turns the object relative to the finger the way PhysX 4.1's row does, bounded by ``mu N r``, but softer:
PhysX 4.1's row reaches its target within a physics step, the spring about 68% of the way
(``TWIST_SPRING_FRACTION``). A patch begins where a finger touches a body and lasts, as in PhysX 4.1, while its
normal stays within ``PXC_SAME_NORMAL`` of where it began in both bodies; the spring is removed in the physics step
after its contact ends. The spring's parent is not the finger link itself but the link's *holder*, a body with no
collision shape locked to the link (``make_holder``): a PhysX joint switches off every contact between the two
bodies it joins but for a shape pair that already touches, so a spring joined to the finger would let the finger
pass through the other hulls of an object made of several (the mustard bottle has 3, the tomato soup can 4).
Not emulated: PhysX 4.1 also starts a patch over once any of its friction rows clamps, which SAPIEN 3 does not
report.

The finger shapes keep no PhysX torsional radius of their own (``FingerTorsion.take_radii``), so a patch that happens
to have one anchor here is not given the friction twice.
"""

from __future__ import annotations

import math

import numpy as np
import sapien
from sapien import physx

from ..benchmark.rotations import quat_conjugate, quat_multiply, quat_to_matrix
from .contacts import as_patch
from .physx41 import CORRELATION_DISTANCE, FRICTION_BIAS, SAME_NORMAL

# the twist spring's damping (force mode): stiff enough that only its bound limits it
TWIST_DAMPING = 1e5
# the twist spring's stiffness, f / (1 - f) times TWIST_DAMPING / dt: with this f it turns the two bodies about 68%
# of the way to its target in one physics step (tests/test_torsion.py). The value came from reading PhysX 4.1's bias
# per physics step, and every figure of fix 7 was measured with it; PhysX 4.1 biases per substep and its row reaches
# the target within the step, but a spring that does (f = 0.99) loses most of the closed-loop agreement (docs:
# fidelity page, fix 7, "How stiff the row is"): the softness stands in for what of PhysX 4.1's row is not emulated
TWIST_SPRING_FRACTION = 1.0 - math.exp(-FRICTION_BIAS)
# a finger link's holder: light next to the arm behind the finger, and with enough inertia that the spring turns
# the object rather than the holder within the solver's iterations (the lock passes the rest on to the finger): with
# 1e-4 kg m^2 and more the off-centre standing grasp comes out as with the spring joined to the finger itself, with
# 1e-5 it does not (docs: fidelity page, fix 7)
HOLDER_MASS = 1e-3
HOLDER_INERTIA = 1e-4
# the lock's rotation drive (force mode): the holder turns with its link, to a few milliradians under the springs
HOLDER_LOCK_STIFFNESS = 1e6
HOLDER_LOCK_DAMPING = 1e4


def _wide(q) -> np.ndarray:
    return np.asarray(q, dtype=np.float64)


def body_rotation(pose_q, frame_q) -> np.ndarray:
    """A body frame's world rotation, ``pose_q * frame_q`` [w, x, y, z], in float64. SAPIEN's poses are float32; in
    float32 a patch that has not turned reads an angle of up to about 1e-7 rad, and the twist spring is stiff
    enough that rounding of that size moves closed-loop outcomes (docs: fidelity page, fix 7)."""
    return quat_multiply(_wide(pose_q), _wide(frame_q))


def physx41_torsion_angle(q0, q1, relative_q, normal) -> float:
    """PhysX 4.1's torsion-row angle (its error is minus this): body 0's and body 1's world body-frame rotations
    ``q0``, ``q1``, their relative rotation when the patch began ``relative_q`` (``q0^* q1`` then) and the world
    contact normal, quaternions [w, x, y, z]. ``DyTGSContactPrep.cpp``: ``deltaQ = (q0 relQ)^* q1``, ``temp =
    (deltaQ.x n.x, deltaQ.y n.y, deltaQ.z n.z, deltaQ.w)``, ``atan(temp . n / temp.w)`` (0 if ``|temp| <= 1e-6``)."""
    dw, dx, dy, dz = (float(v) for v in quat_multiply(quat_conjugate(quat_multiply(q0, relative_q)), q1))
    nx, ny, nz = (float(v) for v in normal)
    tx, ty, tz = dx * nx, dy * ny, dz * nz
    if math.sqrt(tx * tx + ty * ty + tz * tz + dw * dw) <= 1e-6:
        return 0.0
    along = tx * nx + ty * ny + tz * nz
    if dw == 0.0:
        return math.copysign(math.pi / 2, along)
    return math.atan(along / dw)


def normal_frame(normal: np.ndarray, point: np.ndarray) -> sapien.Pose:
    """A world frame at ``point`` whose x axis (a drive's twist axis) is ``normal``."""
    nx, ny, nz = (float(v) for v in normal)
    length = math.sqrt(nx * nx + ny * ny + nz * nz)
    nx, ny, nz = nx / length, ny / length, nz / length
    # y = helper x n, helper the world z (or x where the normal is near z)
    if abs(nz) < 0.9:
        yx, yy, yz = -ny, nx, 0.0
    else:
        yx, yy, yz = 0.0, -nz, ny
    ly = math.sqrt(yx * yx + yy * yy + yz * yz)
    yx, yy, yz = yx / ly, yy / ly, yz / ly
    m = np.eye(4)
    m[:3, 0] = (nx, ny, nz)
    m[:3, 1] = (yx, yy, yz)
    m[:3, 2] = (ny * yz - nz * yy, nz * yx - nx * yz, nx * yy - ny * yx)
    m[:3, 3] = point
    return sapien.Pose(m)


def twist_stiffness(dt: float, fraction: float = TWIST_SPRING_FRACTION) -> float:
    """The twist spring's stiffness for a physics step ``dt`` (``TWIST_SPRING_FRACTION``)."""
    return fraction / (1.0 - fraction) * TWIST_DAMPING / dt


def torsional_radius(radius: float, min_radius: float, penetration: float) -> float:
    """PhysX's patch radius for torsional friction: ``max(min_radius, sqrt(penetration * radius))``."""
    return max(min_radius, float(np.sqrt(max(penetration, 0.0) * radius)))


def single_anchor(points: np.ndarray) -> bool:
    """PhysX 4.1 keeps one friction anchor for these contact points (none farther than the correlation distance
    from another)."""
    if len(points) < 2:
        return True
    gaps = points[:, None, :] - points[None, :, :]
    return bool((gaps * gaps).sum(axis=-1).max() <= CORRELATION_DISTANCE ** 2)


def make_holder(link) -> physx.PhysxRigidDynamicComponent:
    """A body with no collision shape, locked to ``link`` where it stands now (its position on all three axes, its
    rotation by a stiff drive) and added to the link's scene, without gravity."""
    entity = sapien.Entity()
    entity.name = f"{link.name}_torsion_holder"
    holder = physx.PhysxRigidDynamicComponent()
    entity.add_component(holder)
    entity.set_pose(link.entity_pose)
    link.entity.scene.add_entity(entity)
    holder.set_mass(HOLDER_MASS)
    holder.set_inertia([HOLDER_INERTIA] * 3)
    holder.set_disable_gravity(True)
    lock = physx.PhysxDriveComponent(holder)
    entity.add_component(lock)
    lock.parent = link
    for axis in ("x", "y", "z"):
        getattr(lock, f"set_limit_{axis}")(0.0, 0.0)  # locked
    lock.set_drive_property_slerp(HOLDER_LOCK_STIFFNESS, HOLDER_LOCK_DAMPING)
    return holder


class FingerTorsion:
    """The fingers' torsional friction, refreshed before every physics step (``update``).

    ``body_frames``: for a finger link, by name, the rotation of its body frame (PhysX's centre-of-mass frame, which
    PhysX 4.1's angle is taken in) in the link frame, [w, x, y, z], where SIMPLER's engine chose a different one from
    this engine's ``cmass_local_pose`` for the same inertia; the other links keep theirs."""

    def __init__(self, px_system, finger_links, robot_links, body_frames: dict | None = None):
        self.px = px_system
        self.radii = self.take_radii(finger_links)
        self.robot = {id(link) for link in robot_links}
        self.fingers = {id(link): link for link in finger_links}
        frames = body_frames or {}
        # SAPIEN 3 prefixes a link's name with its scene and robot
        self.body_frames = {id(link): _wide(next((q for name, q in frames.items() if link.name.endswith(name)),
                                                 link.cmass_local_pose.q)) for link in finger_links}
        self.dt = px_system.timestep
        self.stiffness = twist_stiffness(self.dt)
        self.drives: dict[tuple[int, int], physx.PhysxDriveComponent] = {}
        self.holders: dict[int, physx.PhysxRigidDynamicComponent] = {}  # by finger link, made at its first contact
        # (finger, body) -> the patch's relative rotation q_body^* q_finger and its normal in each body frame
        self.patches: dict[tuple[int, int], tuple[tuple, np.ndarray, np.ndarray]] = {}

    @staticmethod
    def take_radii(finger_links) -> dict[int, tuple[float, float]]:
        """Each finger link's (patch radius, min patch radius), as its shapes were given them; the shapes then keep
        none, so PhysX adds no torsional friction of its own."""
        radii = {}
        for link in finger_links:
            shapes = link.get_collision_shapes()
            radii[id(link)] = (max(s.patch_radius for s in shapes), max(s.min_patch_radius for s in shapes))
            for s in shapes:
                s.set_patch_radius(0.0)
                s.set_min_patch_radius(0.0)
        return radii

    def _pressed(self):
        """(finger link, free body, contact normal from the finger into the body, contact centre, impulse bound) for
        each finger contact that PhysX 4.1 would give torsional friction."""
        for contact in self.px.get_contacts():
            b0, b1 = contact.bodies
            if id(b0) in self.fingers:
                if id(b1) in self.robot:
                    continue
                finger, body, side = b0, b1, 0
            elif id(b1) in self.fingers:
                if id(b0) in self.robot:
                    continue
                finger, body, side = b1, b0, 1
            else:
                continue
            if not isinstance(body, physx.PhysxRigidDynamicComponent) or body.kinematic:
                continue
            patch = as_patch(contact, body)
            if patch is None or not single_anchor(patch.positions):
                continue
            body_shape = contact.shapes[1 - side]
            radius, min_radius = self.radii[id(finger)]
            penetration = -min(p.separation for p in contact.points)
            r = torsional_radius(max(radius, body_shape.patch_radius), max(min_radius, body_shape.min_patch_radius),
                                 penetration)
            if r <= 0.0:
                continue
            yield finger, body, patch.normal, patch.centre, patch.static_friction * patch.normal_impulse * r

    def update(self) -> None:
        active = set()
        for finger, body, normal, centre, bound in self._pressed():
            key = (id(finger), id(body))
            q_body = body_rotation(body.entity_pose.q, body.cmass_local_pose.q)
            q_finger = body_rotation(finger.entity_pose.q, self.body_frames[id(finger)])
            r_body, r_finger = quat_to_matrix(q_body), quat_to_matrix(q_finger)
            patch = self.patches.get(key)
            if patch is not None:
                _, in_body, in_finger = patch
                held_body, held_finger = r_body @ in_body, r_finger @ in_finger
                if held_body @ held_finger < SAME_NORMAL or held_body @ normal < SAME_NORMAL:
                    patch = None  # PhysX 4.1 starts the patch over
            if patch is None:
                patch = self.patches[key] = (quat_multiply(quat_conjugate(q_body), q_finger), r_body.T @ normal,
                                             r_finger.T @ normal)
            holder = self.holders.get(id(finger))
            if holder is None:
                holder = self.holders[id(finger)] = make_holder(finger)
            drive = self.drives.get(key)
            if drive is None:
                drive = self.drives[key] = physx.PhysxDriveComponent(body)
                body.entity.add_component(drive)
                drive.parent = holder
            angle = physx41_torsion_angle(q_body, q_finger, patch[0], normal)
            frame = normal_frame(normal, centre)
            drive.set_pose_in_parent(holder.entity_pose.inv() * frame)
            drive.set_pose_in_child(body.entity_pose.inv() * frame)
            drive.set_drive_target(sapien.Pose(q=[math.cos(angle / 2.0), math.sin(angle / 2.0), 0.0, 0.0]))
            drive.set_drive_property_twist(self.stiffness, TWIST_DAMPING, force_limit=bound)
            active.add(key)
        for key in [k for k in self.drives if k not in active]:  # contacts that ended: their drives go
            drive = self.drives.pop(key)
            drive.entity.remove_component(drive)
            self.patches.pop(key, None)
