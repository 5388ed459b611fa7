"""Object catalogue (SIMPLER's models and YCB scans), prompt names, and building objects as ManiSkill actors."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import yaml

from . import assets, paths, protocol
from .errors import OodBenchError

SIMPLER_MODELS = "data/custom/models"
SIMPLER_INFO = "data/custom/info_pick_custom_v0.json"
# words SIMPLER drops from a model id to form the object's name in the instruction (CustomSceneEnv)
_DROPPED_WORDS = {"opened", "light", "generated", "modified", "objaverse", "bridge", "baked", "v2"}


class UnknownObject(OodBenchError, KeyError):
    """No object of that id in ``scenes/objects.yaml``."""


def simpler_instruction_name(model_id: str) -> str:
    """SIMPLER's ``_get_instruction_obj_name``: 'opened_coke_can' -> 'coke can', 'green_cube_3cm' -> 'green cube'."""
    words = [w for w in model_id.split("_") if w not in _DROPPED_WORDS and not w.endswith("cm")]
    return " ".join(words)


def prompt_for(object_id: str) -> str:
    """The language instruction of an episode whose target is ``object_id``, e.g. ``"pick coke can"``."""
    return protocol.instruction(get(object_id).prompt)


@dataclass(frozen=True)
class ObjectModel:
    id: str
    source: str  # "simpler" | "ycb"
    model: str
    prompt: str
    kind: str
    rest_quat: tuple = (1.0, 0.0, 0.0, 0.0)
    distractor: bool = True  # may be drawn as a distractor by scripts/generate_distractor_layouts.py

    def files(self) -> dict:
        """Visual mesh, collision mesh(es), half extents and density, from the asset cache."""
        if self.source == "simpler":
            folder = assets.raw_file(assets.SIMPLER_REPO, f"{SIMPLER_MODELS}/{self.model}/collision.obj").parent
            info = _simpler_info()[self.model]
            lo, hi = np.array(info["bbox"]["min"]), np.array(info["bbox"]["max"])
            return dict(visual=folder / "textured.dae", collisions=[folder / "collision.obj"],
                        half_extents=(hi - lo) / 2 * info["scales"][0], density=float(info["density"]),
                        scale=float(info["scales"][0]))
        folder, meta = assets.prepared_ycb(self.model)
        return dict(visual=folder / "visual.obj", collisions=sorted(folder.glob("collision_*.obj")),
                    half_extents=np.array(meta["bbox_half_extents_m"]), density=float(meta["density_kg_m3"]),
                    scale=1.0)


@lru_cache(maxsize=1)
def _catalogue_file() -> dict:
    return yaml.safe_load(paths.data_file("scenes", "objects.yaml").read_text())


@lru_cache(maxsize=1)
def catalogue() -> dict[str, ObjectModel]:
    return {oid: ObjectModel(id=oid, **{**spec, "rest_quat": tuple(spec.get("rest_quat", (1.0, 0.0, 0.0, 0.0)))})
            for oid, spec in _catalogue_file()["objects"].items()}


def physics() -> dict:
    return dict(_catalogue_file()["physics"])


def get(object_id: str) -> ObjectModel:
    try:
        return catalogue()[object_id]
    except KeyError:
        raise UnknownObject(f"unknown object {object_id!r}; known: {', '.join(sorted(catalogue()))}") from None


@lru_cache(maxsize=1)
def _simpler_info() -> dict:
    return json.loads(assets.raw_file(assets.SIMPLER_REPO, SIMPLER_INFO).read_text())


def build_actor(scene, model: ObjectModel, name: str, initial_xyz=(0.0, 0.0, -5.0)):
    """A dynamic ManiSkill actor with SIMPLER's material and damping (damping is set by the env after build)."""
    import sapien
    import sapien.physx as physx

    phys = physics()
    files = model.files()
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
