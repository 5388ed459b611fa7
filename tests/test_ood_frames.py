"""The frame with the YCB targets and distractors: ours against SIMPLER's renderer on the same meshes and states.

``tests/data/simpler_ood_frames.npz`` holds SIMPLER's frames (its SAPIEN 2.2.2 renderer, driven by
``fidelity/simpler/render_states.py``) of the scripted oracle's states in 8 OOD episodes (every target, alone and
among distractors, all four robot textures), 3 steps each; ``python -m fidelity.ood_frames`` prints the table.
"""

from __future__ import annotations

import pytest

from fidelity import ood_frames
from fidelity.frames import whole_frame_sha256

REFERENCE = ood_frames.load_reference()
# measured 57.1 dB at worst (38.8 with SAPIEN 3's own normals at the silhouettes: the arm's outline late in a lift)
MIN_PSNR_DB = 50.0
MAX_FOREGROUND_MEAN_ABS = 0.1  # grey levels over robot and object pixels (measured at most 0.02)
MAX_OBJECTS_MEAN_ABS = 0.1  # grey levels over the objects' pixels (measured at most 0.02)


def test_the_reference_covers_every_target_setting_and_robot_texture():
    from ood_bench.benchmark.suites import find_episode

    episodes = {find_episode(f.episode) for f in REFERENCE}
    assert {(e.suite, e.target) for e in episodes} >= {(s, t) for s in ("single", "distractor")
                                                       for t in ("pear", "mustard_bottle", "tomato_soup_can")}
    assert len({e.robot_texture for e in episodes}) == 4
    assert len(REFERENCE) == len(ood_frames.EPISODES) * len(ood_frames.STEPS)


def test_every_object_of_an_episode_has_its_state():
    from ood_bench.benchmark.suites import find_episode

    for ref in REFERENCE:
        assert [o["object_id"] for o in ref.state["objects"]] == list(find_episode(ref.episode).spec.object_ids)


def test_the_green_screen_gives_simplers_background_to_the_bit():
    from ood_bench.sim import scene

    overlay = scene.load_overlay(640, 512)
    for ref in REFERENCE:
        assert whole_frame_sha256(ref, overlay) == ref.sha256, \
            f"{ref.episode} step {ref.step}: SIMPLER's background differs from our overlay"


@pytest.mark.slow
def test_every_ood_frame_at_the_same_state_matches_simplers_renderer():
    rows = ood_frames.run()
    assert len(rows) == len(REFERENCE)
    for r in rows:
        where = f"{r.episode} step {r.step}"
        assert r.psnr_db >= MIN_PSNR_DB, f"{where}: {r.psnr_db:.1f} dB"
        assert r.foreground_mean_abs <= MAX_FOREGROUND_MEAN_ABS, f"{where}: {r.foreground_mean_abs:.2f} grey levels"
        assert r.objects_mean_abs <= MAX_OBJECTS_MEAN_ABS, f"{where}: objects {r.objects_mean_abs:.2f} grey levels"
