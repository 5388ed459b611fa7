"""SIMPLER's friction across a slide: PhysX 4.1 clamps each friction direction on its own.

Both PhysX versions give a friction patch up to two anchors with two friction rows each, along ``t0`` (the bodies'
relative tangential velocity, once it exceeds 0.01 m/s) and ``t1 = n x t0``, each bounded by ``mu N`` (``N`` the
patch's normal impulse). PhysX 4.1 (SIMPLER's engine) clamps the two rows of an anchor each on its own; PhysX 5.3's
TGS solver, which this project runs as SIMPLER runs TGS, clamps them together, as a circle of radius ``mu N``. So a
body that slides along ``t0``, whose ``t0`` row is at its bound, keeps its whole friction across the slide in
SIMPLER's engine and none here: pushed off its centre, a lying can slides straight on in SIMPLER's env and turns
and slides sideways here (``fidelity.push_probe``; docs: fidelity page, fix 8). Neither clamp is a setting of
SAPIEN 3.

Here the ``t1`` rows come back for every free body sliding on a static one (the table, the ground): before each
physics step, for each such contact whose relative tangential velocity exceeds PhysX 4.1's threshold, a drive from
the world to the body at the contact's centre damps the body's velocity along ``t1`` (bounded by ``mu N`` per
anchor, as PhysX 4.1's rows are) and its turn about the contact normal (bounded by ``mu N`` times each anchor's
lever arm across ``t1``: a patch's two anchors resist a turn with their ``t1`` rows). The anchors are PhysX 4.1's
(``friction_anchors``). Below the threshold PhysX 4.1 fixes the directions and a body at rest keeps its static
friction in both engines, so nothing is added. A drive to the world blocks no contact; it stays on its body and
is slackened when the slide ends. Measured, not yet the benchmark's physics (``SLIDE_FRICTION`` in ``env.py``): it
brings the vertical can's open-loop replays to SIMPLER's and loses off-centre horizontal grasps closed loop.
"""

from __future__ import annotations

import numpy as np
import sapien
from sapien import physx

from .contacts import as_patch
from .physx41 import CORRELATION_DISTANCE, SLIDE_SPEED

# the drive's damping (force mode): stiff enough that only its bounds limit it
ACROSS_DAMPING = 1e5
_ZERO = np.zeros(3, dtype=np.float32)


def friction_anchors(points: np.ndarray, correlation_distance: float = CORRELATION_DISTANCE) -> np.ndarray:
    """PhysX 4.1's friction anchors of a new patch (``growPatches``): the first contact point, and a second one
    once a point lies farther than the correlation distance from it, moved on to whichever later point lies
    farther from the other anchor than the two lie apart."""
    anchors = [points[0]]
    spread = 0.0
    for point in points[1:]:
        if len(anchors) == 1:
            spread = float(np.sum((point - anchors[0]) ** 2))
            if spread > correlation_distance ** 2:
                anchors.append(point)
            continue
        d0, d1 = float(np.sum((point - anchors[0]) ** 2)), float(np.sum((point - anchors[1]) ** 2))
        if d0 > d1 and d0 > spread:
            anchors[1], spread = point, d0
        elif d1 >= d0 and d1 > spread:
            anchors[0], spread = point, d1
    return np.array(anchors)


def across_direction(normal: np.ndarray, velocity: np.ndarray, slide_speed: float = SLIDE_SPEED):
    """``t1 = n x t0`` for a body moving at ``velocity`` relative to the surface, ``t0`` its tangential direction;
    ``None`` while the tangential speed is within PhysX 4.1's threshold (its directions are fixed then)."""
    tangential = velocity - normal * float(normal @ velocity)
    speed = float(np.linalg.norm(tangential))
    if speed * speed <= slide_speed * slide_speed:
        return None
    return np.cross(normal, tangential / speed)


def across_bounds(mu_n: float, anchors: np.ndarray, centre: np.ndarray, normal: np.ndarray,
                  across: np.ndarray) -> tuple[float, float]:
    """(impulse bound along ``t1``, torque-impulse bound about the normal) of PhysX 4.1's ``t1`` rows: ``mu N`` per
    anchor, and for two anchors each one's ``mu N`` times its lever arm across ``t1`` about the centre."""
    along = mu_n * len(anchors)
    if len(anchors) < 2:
        return along, 0.0
    arms = np.cross(anchors - centre, across) @ normal
    return along, mu_n * float(np.abs(arms).sum())


class SlideFriction:
    """PhysX 4.1's friction across a slide for free bodies on static ones, refreshed before every physics step
    (``update``)."""

    @classmethod
    def for_scene(cls, px_system, sim_config) -> "SlideFriction | None":
        """The emulation for a scene solved by TGS (ManiSkill's ``SimConfig``); ``None`` under PGS, which clamps each
        friction direction on its own already, as PhysX 4.1 does."""
        return cls(px_system) if sim_config.scene_config.enable_tgs else None

    def __init__(self, px_system):
        self.px = px_system
        self.drives: dict[tuple[int, int], physx.PhysxDriveComponent] = {}
        self._engaged: set[tuple[int, int]] = set()

    @property
    def engaged(self) -> frozenset:
        """The (body, static body) pairs, by ``id``, whose drives act in the coming physics step."""
        return frozenset(self._engaged)

    def _moving(self) -> set[int]:
        """The free bodies (by ``id``) faster than PhysX 4.1's threshold: only they can slide (a contact's tangential
        speed is at most the body's), so a scene at rest costs no contact query."""
        limit = SLIDE_SPEED * SLIDE_SPEED
        moving = set()
        for body in self.px.get_rigid_dynamic_components():
            if not body.kinematic:
                v = body.linear_velocity
                if float(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) > limit:
                    moving.add(id(body))
        return moving

    def _sliding(self, moving: set[int]):
        """(body, static body, contact normal into the body, contact centre, t1, bound along t1, bound about n)
        for each contact of a free body sliding on a static one."""
        for contact in self.px.get_contacts():
            b0, b1 = contact.bodies
            if isinstance(b1, physx.PhysxRigidStaticComponent):
                body, ground = b0, b1
            elif isinstance(b0, physx.PhysxRigidStaticComponent):
                body, ground = b1, b0
            else:
                continue
            if id(body) not in moving:
                continue
            patch = as_patch(contact, body)
            if patch is None:
                continue
            across = across_direction(patch.normal, np.asarray(body.linear_velocity, dtype=np.float64))
            if across is None:
                continue
            anchors = friction_anchors(patch.positions)
            along, about = across_bounds(patch.static_friction * patch.normal_impulse, anchors, patch.centre,
                                         patch.normal, across)
            yield body, ground, patch.normal, patch.centre, across, along, about

    def update(self) -> None:
        engaged = set()
        moving = self._moving()
        for body, ground, normal, centre, across, along, about in (self._sliding(moving) if moving else ()):
            key = (id(body), id(ground))
            drive = self.drives.get(key)
            if drive is None:
                drive = self.drives[key] = physx.PhysxDriveComponent(body)  # its parent: the world
                body.entity.add_component(drive)
                drive.set_drive_velocity_target(_ZERO, _ZERO)
            frame = np.eye(4)
            frame[:3, 0], frame[:3, 1], frame[:3, 2], frame[:3, 3] = normal, across, np.cross(normal, across), centre
            pose = sapien.Pose(frame)
            drive.set_pose_in_parent(pose)
            drive.set_pose_in_child(body.entity_pose.inv() * pose)
            drive.set_drive_property_y(0.0, ACROSS_DAMPING, force_limit=along)
            drive.set_drive_property_twist(0.0, ACROSS_DAMPING if about > 0.0 else 0.0, force_limit=about)
            engaged.add(key)
        for key in self._engaged - engaged:  # slides that ended: their drives go slack
            drive = self.drives[key]
            drive.set_drive_property_y(0.0, 0.0, force_limit=0.0)
            drive.set_drive_property_twist(0.0, 0.0, force_limit=0.0)
        self._engaged = engaged
