"""The policy's frame: ours at SIMPLER's recorded state against SIMPLER's own frame of that state.

``tests/data/simpler_frames.npz`` is a compact copy of SIMPLER's own rendered frames (8
scripted episodes over the 4 robot textures, 7 steps each, rendered by SIMPLER's SAPIEN 2.2.2 on lavapipe);
``python -m fidelity.frames`` prints the whole table.
"""

from __future__ import annotations

import pytest

from fidelity import frames
from fidelity.frames import whole_frame_sha256

REFERENCE = frames.load_reference()
# whole image (the acceptance: 40 dB); measured 53.5 at worst, 42.1 with SAPIEN 3's own normals at the silhouettes,
# 17-27 dB late in the approach before SIMPLER's near plane and robot material
MIN_PSNR_DB = 50.0
MAX_FOREGROUND_MEAN_ABS = 0.1  # grey levels, over robot and object pixels (the acceptance: 3; measured at most 0.014)


def test_the_reference_covers_every_robot_texture_and_orientation():
    assert {f.robot_texture for f in REFERENCE} == {"none", "recolor_tabletop_visual_matching_1",
                                                    "recolor_tabletop_visual_matching_2",
                                                    "recolor_cabinet_visual_matching_1"}
    assert {f.orientation for f in REFERENCE} == {"horizontal", "vertical", "standing"}
    assert len(REFERENCE) == 56


def test_the_green_screen_gives_simplers_background_to_the_bit():
    from ood_bench.sim import scene

    overlay = scene.load_overlay(640, 512)
    for ref in REFERENCE:
        assert whole_frame_sha256(ref, overlay) == ref.sha256, \
            f"{ref.episode} step {ref.step}: SIMPLER's background differs from our overlay"


@pytest.mark.slow
def test_every_frame_at_simplers_state_matches_simplers_frame():
    rows = frames.run()
    assert len(rows) == len(REFERENCE)
    for r in rows:
        where = f"{r.episode} step {r.step}"
        assert r.psnr_db >= MIN_PSNR_DB, f"{where}: {r.psnr_db:.1f} dB"
        assert r.foreground_mean_abs <= MAX_FOREGROUND_MEAN_ABS, f"{where}: {r.foreground_mean_abs:.2f} grey levels"
