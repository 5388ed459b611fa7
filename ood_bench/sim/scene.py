"""The static part of SIMPLER's Google pick-coke-can scene: table, floor, lights, and the green-screen overlay.

SIMPLER's stage mesh (google_pick_coke_can_1_v4.glb) is not published in a usable form, and in visual
matching every pixel of it is replaced by the real photo anyway, so only its collision surface matters:
a box whose top is SIMPLER's ``scene_table_height`` (0.87 m) on the footprint of SIMPLER's own fallback
table (``dummy_tabletop``), over a floor whose top is at SIMPLER's ground offset (0.017 m).
"""

from __future__ import annotations

import cv2
import numpy as np
import sapien

from ..benchmark import assets, protocol

TABLE_TOP_Z = protocol.table_height()  # scenes/suites.yaml
TABLE_CENTER_XY = (-0.295, 0.21)  # dummy_tabletop box centre (local -0.295 + scene offset (0, -0.21)...)
TABLE_HALF_XY = (0.63 / 2, 0.615 / 2)
TABLE_TOP_XY = tuple((c - h, c + h) for c, h in zip(TABLE_CENTER_XY, TABLE_HALF_XY))  # (x range, y range)
GROUND_TOP_Z = 0.017
TABLE_COLOR = [(168 / 255) ** 2.2, (120 / 255) ** 2.2, (79 / 255) ** 2.2, 1.0]
OVERLAY_PATH = "data/real_inpainting/google_coke_can_real_eval_1.png"
GREEN_SCREENED_NAMES = ("table", "ground")  # what the overlay replaces; everything else stays rendered

AMBIENT_LIGHT = [0.3, 0.3, 0.3]
DIRECTIONAL_LIGHTS = [  # direction, colour (SIMPLER GraspSingleInSceneEnv._setup_lighting, no shadows)
    ([0, 0, -1], [2.2, 2.2, 2.2]),
    ([-1, -0.5, -1], [0.7, 0.7, 0.7]),
    ([1, 1, -1], [0.7, 0.7, 0.7]),
]


def build_table_and_ground(scene):
    """Static table box (top at ``TABLE_TOP_Z``) and floor box (top at 0.017 m); returns (table, ground)."""
    half_z = (TABLE_TOP_Z - GROUND_TOP_Z) / 2
    builder = scene.create_actor_builder()
    half = [TABLE_HALF_XY[0], TABLE_HALF_XY[1], half_z]
    builder.add_box_collision(half_size=half)
    builder.add_box_visual(half_size=half, material=sapien.render.RenderMaterial(
        base_color=TABLE_COLOR, roughness=0.3, specular=0.8))
    builder.initial_pose = sapien.Pose(p=[TABLE_CENTER_XY[0], TABLE_CENTER_XY[1], GROUND_TOP_Z + half_z])
    table = builder.build_static(name="table")

    builder = scene.create_actor_builder()
    builder.add_box_collision(half_size=[5.0, 5.0, GROUND_TOP_Z / 2])
    builder.add_box_visual(half_size=[5.0, 5.0, GROUND_TOP_Z / 2],
                           material=sapien.render.RenderMaterial(base_color=[0.5, 0.5, 0.5, 1]))
    builder.initial_pose = sapien.Pose(p=[0, 0, GROUND_TOP_Z / 2])
    ground = builder.build_static(name="ground")
    return table, ground


# A bit of SAPIEN's "ignore group" (collision group 2): two shapes that both have it (and the same id group, 3)
# never generate contacts. The static table and floor and the robot's links fixed to its fixed base get it: none of
# them can move another, so their contacts (the wheels on the floor: 8 pairs every substep) are PhysX work whose
# impulses are zero. Every other pair is untouched. ManiSkill's own robots use the low bits; this is the top one.
FIXED_PAIRS_IGNORE_BIT = 31


def ignore_fixed_pairs(static_actors, fixed_links) -> None:
    """No contacts between any two of ``static_actors`` (ManiSkill actors) and ``fixed_links`` (ManiSkill links that
    cannot move), set before the scene's first step."""
    for item in list(static_actors) + list(fixed_links):
        item.set_collision_group_bit(group=2, bit_idx=FIXED_PAIRS_IGNORE_BIT, bit=1)


def add_lighting(scene):
    scene.set_ambient_light(AMBIENT_LIGHT)
    for direction, color in DIRECTIONAL_LIGHTS:
        scene.add_directional_light(direction, color, shadow=False)


def load_overlay(width: int, height: int) -> np.ndarray:
    """The real photo as RGB uint8 at the camera size, computed as SIMPLER computes it, so that every background
    pixel is SIMPLER's: scaled to [0, 1] and resized bilinearly in float64, written into the camera's float32
    colour image, and truncated to uint8 as that image is."""
    path = assets.raw_file(assets.SIMPLER_REPO, OVERLAY_PATH)
    image = cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB) / 255
    resized = cv2.resize(image, (width, height)).astype(np.float32)
    return np.uint8(np.clip(resized, 0, 1) * 255)


def green_screen(rgb: np.ndarray, segmentation: np.ndarray, keep_ids: np.ndarray, overlay: np.ndarray) -> np.ndarray:
    """Replace every pixel whose actor id is not in ``keep_ids`` by the overlay (arrays ..., H, W[, 3])."""
    keep = np.isin(segmentation, keep_ids)[..., None]
    return np.where(keep, rgb, overlay)
