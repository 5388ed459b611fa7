"""The catalogue's objects as ManiSkill actors, with SIMPLER's material (damping is set by the env after build)."""

from __future__ import annotations

import sapien
import sapien.physx as physx

from ..benchmark import assets
from ..benchmark.catalogue import ObjectModel, physics


def build_actor(scene, model: ObjectModel, name: str, initial_xyz=(0.0, 0.0, -5.0)):
    """A dynamic ManiSkill actor of ``model`` with SIMPLER's material; returns it and the model's files."""
    phys = physics()
    files = assets.object_files(model)
    builder = scene.create_actor_builder()
    material = physx.PhysxMaterial(phys["static_friction"], phys["dynamic_friction"], phys["restitution"])
    scale = [files["scale"]] * 3
    for collision in files["collisions"]:
        builder.add_multiple_convex_collisions_from_file(
            filename=str(collision), scale=scale, material=material, density=files["density"])
    builder.add_visual_from_file(filename=str(files["visual"]), scale=scale)
    builder.initial_pose = sapien.Pose(p=list(initial_xyz))
    actor = builder.build(name=name)
    return actor, files
