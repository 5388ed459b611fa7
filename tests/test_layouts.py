"""The distractor sampler's geometry (no simulator)."""

import numpy as np
import pytest

from ood_bench.benchmark.layouts import (
    GAP,
    Candidate,
    SceneGeometry,
    inside_table,
    overlaps,
    rested_extents,
    sample_layout,
)
from ood_bench.benchmark.rotations import quat_multiply

# the scene as the env reports it (test_env.py checks these against the env)
SCENE = SceneGeometry(camera_xy=np.array([0.2040, 0.2004]), gripper_start_xy=np.array([-0.0894, 0.4184]),
                      table_xy=((-0.61, 0.02), (-0.0975, 0.5175)))
POOL = [Candidate("coke_can", 0.033, "can", True, 0.123), Candidate("pepsi_can", 0.033, "can", True, 0.123),
        Candidate("apple", 0.04, "fruit", True, 0.08), Candidate("sponge", 0.05, "box", True, 0.036),
        Candidate("sugar_box", 0.047, "box", False, 0.176), Candidate("lemon", 0.03, "fruit", False, 0.053),
        Candidate("master_chef_can", 0.051, "can", False, 0.14)]


def test_rested_extents_of_a_standing_can():
    radius, height = rested_extents([0.033, 0.0615, 0.033], (0.7071068, 0.7071068, 0, 0))
    assert abs(radius - 0.033) < 1e-6 and abs(height - 0.123) < 1e-6


def test_quat_multiply_identity_and_yaw():
    q = np.array([0.7071068, 0.7071068, 0, 0])
    np.testing.assert_allclose(quat_multiply([1, 0, 0, 0], q), q)
    yaw90 = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
    np.testing.assert_allclose(quat_multiply(yaw90, yaw90), [0, 0, 0, 1], atol=1e-7)


def test_layouts_are_valid_and_seeded():
    target_xy, target_r = np.array([-0.235, 0.2]), 0.034
    for seed in range(30):
        layout = sample_layout(np.random.default_rng(seed), SCENE, target_xy, target_r, "can", POOL, target_height=0.1)
        assert layout is not None
        assert 3 <= len(layout) <= 5
        assert any(c.simpler for c in POOL if c.object_id in {p.object_id for p in layout})
        placed = [(target_xy, target_r)]
        radius = {c.object_id: c.radius for c in POOL}
        for p in layout:
            assert inside_table(p.xy, radius[p.object_id], SCENE.region)
            assert not overlaps(p.xy, radius[p.object_id], placed, gap=GAP - 1e-9)
            placed.append((p.xy, radius[p.object_id]))
        occluder = next(p for p in layout if p.role == "occluder")
        # in front of the target as the camera sees it: closer to the camera than the target
        assert np.linalg.norm(occluder.xy - SCENE.camera_xy) < np.linalg.norm(target_xy - SCENE.camera_xy)
        assert {p.role for p in layout} >= {"occluder", "path"}
    a = sample_layout(np.random.default_rng(7), SCENE, target_xy, target_r, "can", POOL, target_height=0.1)
    b = sample_layout(np.random.default_rng(7), SCENE, target_xy, target_r, "can", POOL, target_height=0.1)
    assert [(p.object_id, tuple(p.xy)) for p in a] == [(p.object_id, tuple(p.xy)) for p in b]


def test_the_region_is_the_table_top_inside_its_margins():
    (x0, x1), (y0, y1) = SCENE.region
    assert (x0, x1, y0, y1) == pytest.approx((-0.55, 0.01, -0.09, 0.51))
