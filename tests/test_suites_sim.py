"""Every OOD episode in simulation: committed layouts settle as recorded, targets are visible, ids replay."""

import numpy as np
import pytest

from ood_bench.benchmark import suites

pytestmark = pytest.mark.slow
MIN_TARGET_PIXELS = 150  # the smallest target (the pear at the far corner) covers ~600 pixels unoccluded


def test_same_episode_id_gives_the_same_settled_poses(env):
    episode = suites.find_episode("distractor/pear/017")
    runs = []
    for _ in range(2):
        env.reset(options={"episode": episode.spec})
        runs.append({k: v.astype(np.float64) for k, v in env.settled_poses.items()})
    assert runs[0].keys() == runs[1].keys()
    for name in runs[0]:
        np.testing.assert_allclose(runs[0][name][:3], runs[1][name][:3], atol=1e-6, err_msg=name)


def test_every_ood_episode_settles_as_recorded_with_the_target_visible(env):
    layouts = suites.load_layouts("distractor_layouts.json")["episodes"]
    problems = []
    for episode in suites.episodes("ood"):
        obs, _ = env.reset(options={"episode": episode.spec})
        pixels = env.target_pixel_count(obs)
        if pixels < MIN_TARGET_PIXELS:
            problems.append(f"{episode.id}: target covers only {pixels} pixels")
        if episode.suite != "distractor":
            continue
        recorded = layouts[episode.id]["settled"]
        for name, pose in env.settled_poses.items():
            if np.linalg.norm(pose[:3] - np.asarray(recorded[name][:3])) > 2e-3:
                problems.append(f"{episode.id}: {name} settled {np.linalg.norm(pose[:3] - recorded[name][:3]):.4f} m "
                                f"from its recorded pose (physics changed? scripts/generate_distractor_layouts.py "
                                f"--resettle)")
        # no interpenetration: no contact between objects deeper than 2 mm after settling
        for contact in env.scene.px.get_contacts():
            depth = min((p.separation for p in contact.points), default=0.0)
            if depth < -2e-3:
                names = [b.entity.name for b in contact.bodies]
                problems.append(f"{episode.id}: {names} interpenetrate by {-depth * 1000:.1f} mm")
    assert not problems, "\n".join(problems[:20])
