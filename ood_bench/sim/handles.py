"""The SAPIEN objects behind ManiSkill's structs, for the calls ManiSkill's public API does not make.

ManiSkill's ``Actor``, ``Articulation``, ``Link`` and ``ArticulationJoint`` batch SAPIEN objects over
sub-scenes; ood-bench uses their public API everywhere it has the call. Three things need the SAPIEN
object itself: matching the bodies a ``PhysxContact`` names (the grasp and lift metrics), the controllers'
per-substep drive targets and joint reads (a ManiSkill call per joint and substep would convert to torch
171 times a control step), and pinocchio IK. This module is the one place that reaches behind a struct, and
it refuses anything but the single CPU sub-scene SIMPLER's protocol runs on.
"""

from __future__ import annotations

import sapien.physx as physx


def sapien_object(struct):
    """The one SAPIEN object (entity, articulation, link or joint) a ManiSkill struct manages."""
    objs = struct._objs
    if len(objs) != 1:
        raise RuntimeError(f"{type(struct).__name__} manages {len(objs)} SAPIEN objects: ood-bench runs on the "
                           f"CPU simulation with one environment, as SIMPLER does")
    return objs[0]


def rigid_body(actor) -> physx.PhysxRigidBodyComponent:
    """The PhysX body component of a ManiSkill ``Actor`` (the object a contact names)."""
    body = sapien_object(actor).find_component_by_type(physx.PhysxRigidBodyComponent)
    if body is None:
        raise RuntimeError(f"actor {actor.name!r} has no rigid body")
    return body
