"""SIMPLER's torsional friction on the fingers' contacts, which PhysX 5.3 does not give them.

SIMPLER gives its finger links a torsional patch radius (0.1 m; the nails 0.01 m): the friction that resists an
object twisting about the contact normal, up to ``mu N r``. Both PhysX versions apply it only to a friction patch
with a single anchor, and they pick anchors differently: PhysX 4.1 (SIMPLER's) adds a patch's second anchor only
where its contact points lie more than the friction correlation distance (0.025 m) apart, so every finger patch
keeps one anchor and its torsional friction; PhysX 5.3 adds the second anchor at 0.1 um, so a finger patch here
has two and none (docs: fidelity page, fix 7). Neither rule is a setting in SAPIEN 3, so each finger contact with a
free body that PhysX 4.1 would give one anchor gets the friction back here, as PhysX 4.1's torsion row works: a
twist drive about the contact normal that holds the body's twist to the finger's from where the contact began
(its error corrected at 0.8 / dt, PhysX 4.1's friction bias) and at the finger's spin, its impulse per physics
step bounded by ``mu N r`` with ``N`` the contact's normal impulse in the step before and ``r`` PhysX's radius from
the two shapes' radii and the penetration. The drive joins the body to the world, following the finger: a joint to
the finger itself would switch off their contacts. So the finger never feels the reaction, and where two fingers'
drives disagree they push the hand with torques real torsion never exerts: that is why this is off by default
(docs: fidelity page, fix 7, "Is the gain the torsion's?").

The finger shapes keep no PhysX torsional radius of their own (``FingerTorsion.take_radii``), so a patch that happens
to have one anchor here is not given the friction twice.
"""

from __future__ import annotations

import math

import numpy as np
import sapien
from sapien import physx

# PhysX 4.1's default PxSceneDesc::frictionCorrelationDistance (SAPIEN 2 keeps it): a patch whose contacts lie
# farther apart than this gets a second anchor there and no torsional friction
CORRELATION_DISTANCE = 0.025
# the twist drive's damping (force mode): stiff enough that only its bound limits it
TWIST_DAMPING = 1e5
# PhysX 4.1's friction bias: a torsion row corrects its twist error at 0.8 / dt (DyTGSContactPrep.cpp)
TWIST_BIAS = 0.8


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


def rotation_vector(q_after, q_before) -> np.ndarray:
    """The axis-angle vector of the rotation from ``q_before`` to ``q_after`` (unit quaternions [w, x, y, z], world
    frame): ``q_after * conj(q_before)``."""
    aw, ax, ay, az = (float(v) for v in q_after)
    bw, bx, by, bz = (float(v) for v in q_before)
    # q_after * conj(q_before)
    w = aw * bw + ax * bx + ay * by + az * bz
    x = -aw * bx + ax * bw - ay * bz + az * by
    y = -aw * by + ax * bz + ay * bw - az * bx
    z = -aw * bz - ax * by + ay * bx + az * bw
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.zeros(3)
    return np.array([x, y, z]) * (2.0 * math.atan2(s, w) / s)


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


class FingerTorsion:
    """The fingers' torsional friction, refreshed before every physics step (``update``)."""

    def __init__(self, px_system, finger_links, robot_links):
        self.px = px_system
        self.radii = self.take_radii(finger_links)
        self.robot = {id(link) for link in robot_links}
        self.fingers = {id(link): link for link in finger_links}
        self.drives: dict[tuple[int, int], physx.PhysxDriveComponent] = {}
        self.dt = px_system.timestep
        self._last_rotation: dict[int, np.ndarray] = {}  # finger link -> quaternion [w, x, y, z]
        # (twist frame in the body, in the finger) where each contact's patch started, kept while it lasts
        self.anchors: dict[tuple[int, int], tuple[sapien.Pose, sapien.Pose]] = {}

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
        """(finger link, free body, contact normal, contact centre, impulse bound) for each finger contact that PhysX
        4.1 would give torsional friction."""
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
            points = contact.points
            if not points:
                continue
            impulses = np.array([p.impulse for p in points], dtype=np.float64)
            normal_impulse = float(np.sqrt((impulses * impulses).sum(axis=1)).sum())
            positions = np.array([p.position for p in points], dtype=np.float64)
            if normal_impulse <= 0.0 or not single_anchor(positions):
                continue
            finger_shape, body_shape = contact.shapes[side], contact.shapes[1 - side]
            mu = 0.5 * (finger_shape.physical_material.static_friction + body_shape.physical_material.static_friction)
            radius, min_radius = self.radii[id(finger)]
            penetration = -min(p.separation for p in points)
            r = torsional_radius(max(radius, body_shape.patch_radius), max(min_radius, body_shape.min_patch_radius),
                                 penetration)
            if r > 0.0:
                yield finger, body, impulses.sum(axis=0), positions.mean(axis=0), mu * normal_impulse * r

    def update(self) -> None:
        # each finger's spin over the last physics step, from its rotation before and after it (SAPIEN 3 reports a
        # pressed finger's velocity with the solver's position correction in it)
        rotations = {}
        active = set()
        for finger, body, normal, centre, bound in self._pressed():
            key = (id(finger), id(body))
            drive = self.drives.get(key)
            if drive is None:
                # a joint to the finger itself would switch off the finger's contacts with the body
                drive = self.drives[key] = physx.PhysxDriveComponent(body)
                body.entity.add_component(drive)
                drive.set_limit_twist(-np.pi, np.pi)
            if key not in self.anchors:
                frame = normal_frame(normal, centre)
                self.anchors[key] = (body.entity_pose.inv() * frame, finger.entity_pose.inv() * frame)
            in_body, in_finger = self.anchors[key]
            parent = finger.entity_pose * in_finger
            axis = parent.to_transformation_matrix()[:3, 0]
            rotation = rotations.setdefault(id(finger), finger.entity_pose.q)
            before = self._last_rotation.get(id(finger))
            spin = 0.0 if before is None else float(np.dot(rotation_vector(rotation, before), axis)) / self.dt
            drive.set_pose_in_parent(parent)
            drive.set_pose_in_child(in_body)
            drive.set_drive_velocity_target(np.zeros(3), np.array([spin, 0.0, 0.0]))
            drive.set_drive_property_twist(TWIST_BIAS * TWIST_DAMPING / self.dt, TWIST_DAMPING, force_limit=bound)
            active.add(key)
        for key in [k for k in self.anchors if k not in active]:  # contacts that ended: their drives let go
            self.drives[key].set_drive_property_twist(0.0, 0.0, force_limit=0.0)
            del self.anchors[key]
        self._last_rotation = rotations
