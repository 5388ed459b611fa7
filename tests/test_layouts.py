"""The distractor sampler's geometry (no simulator)."""

import numpy as np

from ood_bench.layouts import (CAMERA_XY, GAP, TABLE_REGION, Candidate, inside_table, overlaps, quat_multiply,
                               rested_extents, sample_layout)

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
        layout = sample_layout(np.random.default_rng(seed), target_xy, target_r, "can", POOL, target_height=0.1)
        assert layout is not None
        assert 3 <= len(layout) <= 5
        assert any(c.simpler for c in POOL if c.object_id in {p.object_id for p in layout})
        placed = [(target_xy, target_r)]
        radius = {c.object_id: c.radius for c in POOL}
        for p in layout:
            assert inside_table(p.xy, radius[p.object_id])
            assert not overlaps(p.xy, radius[p.object_id], placed, gap=GAP - 1e-9)
            placed.append((p.xy, radius[p.object_id]))
        occluder = next(p for p in layout if p.role == "occluder")
        # in front of the target as the camera sees it: closer to the camera than the target
        assert np.linalg.norm(occluder.xy - CAMERA_XY) < np.linalg.norm(target_xy - CAMERA_XY)
        assert {p.role for p in layout} >= {"occluder", "path"}
    a = sample_layout(np.random.default_rng(7), target_xy, target_r, "can", POOL, target_height=0.1)
    b = sample_layout(np.random.default_rng(7), target_xy, target_r, "can", POOL, target_height=0.1)
    assert [(p.object_id, tuple(p.xy)) for p in a] == [(p.object_id, tuple(p.xy)) for p in b]


def test_table_region_is_on_the_table():
    (x0, x1), (y0, y1) = TABLE_REGION
    # the 0.87 m table box spans x [-0.61, 0.02] and y [-0.0975, 0.5175]
    assert -0.61 <= x0 < x1 <= 0.02 and -0.0975 <= y0 < y1 <= 0.5175
