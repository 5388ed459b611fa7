"""SIMPLER's agreement figures (Pearson r, MMRV) and the episode pairing of ``fidelity/agreement.py``; no simulator."""

import math

import numpy as np
import pytest

from fidelity import agreement
from fidelity.policy_family import FAMILY, GraspPolicy, grasp_point_at_base


def test_pearson_of_identical_and_of_affine_rates_is_one():
    assert agreement.pearson([0.2, 0.5, 0.9], [0.2, 0.5, 0.9]) == 1.0
    assert agreement.pearson([0.1, 0.2, 0.3], [0.3, 0.5, 0.7]) == pytest.approx(1.0, abs=1e-6)
    assert agreement.pearson([0.4, 0.4], [0.4, 0.4]) == 1.0  # SIMPLER's rule: identical centred vectors


def test_pearson_matches_numpy_and_sees_a_reversed_order():
    a, b = [0.1, 0.8, 0.5, 0.3], [0.2, 0.6, 0.7, 0.1]
    assert agreement.pearson(a, b) == pytest.approx(np.corrcoef(a, b)[0, 1], abs=1e-6)
    assert agreement.pearson([0.1, 0.5, 0.9], [0.9, 0.5, 0.1]) == pytest.approx(-1.0, abs=1e-6)


def test_mmrv_is_zero_for_the_same_order_whatever_the_scale():
    assert agreement.mmrv([0.1, 0.5, 0.9], [0.3, 0.4, 1.0]) == 0.0


def test_mmrv_by_hand():
    # ours orders policy 0 above 1; the reference the other way round, by 0.2; policy 2 is ordered alike
    ours, ref = [0.6, 0.5, 0.9], [0.3, 0.5, 0.8]
    # i=0: violated with j=1 (|0.3-0.5| = 0.2); i=1: with j=0 (0.2); i=2: none
    assert agreement.mmrv(ours, ref) == pytest.approx((0.2 + 0.2 + 0.0) / 3)


def test_mmrv_counts_a_tie_on_one_side_as_a_violation():
    # SIMPLER's strict comparisons: ours ties 0 and 1, the reference puts 1 above 0 by 0.4; for i=1 that is a
    # violation (0.4), for i=0 not (neither side says 0 > 1): mean 0.2
    assert agreement.mmrv([0.5, 0.5], [0.2, 0.6]) == pytest.approx(0.2)
    assert agreement.mmrv([0.2, 0.6], [0.5, 0.5]) == 0.0  # the reference's tie: the gap is 0


def test_shapes_must_agree():
    with pytest.raises(ValueError):
        agreement.pearson([0.1, 0.2], [0.1])
    with pytest.raises(ValueError):
        agreement.mmrv([[0.1]], [[0.1]])


def _episode(policy, orientation, xy, success):
    return dict(policy=policy, orientation=orientation, xy=list(xy), success=success)


def test_summary_pairs_by_policy_orientation_and_xy():
    ref = [_episode("a", "vertical", (-0.35, 0.09), True), _episode("a", "vertical", (-0.35, 0.2), False),
           _episode("b", "vertical", (-0.35, 0.09), False), _episode("b", "vertical", (-0.35, 0.2), False)]
    ours = [_episode("a", "vertical", (-0.35, 0.2), True), _episode("a", "vertical", (-0.35000001, 0.09), True),
            _episode("b", "vertical", (-0.35, 0.09), False)]  # b at 0.2 missing here: not paired
    s = agreement.summary(agreement.pair_episodes(ours, ref), tolerance=0)
    rows = {r["setting"]: r for r in s["table"]}
    assert rows[("a", "vertical")] == dict(setting=("a", "vertical"), n=2, reference=1, ours=2, same_label=1,
                                           difference=1)
    assert rows[("b", "vertical")]["n"] == 1
    assert s["same_label"] == 2 and s["episodes"] == 3
    assert s["over_tolerance"] == [("a", "vertical")]
    assert math.isfinite(s["pearson_r"]) and s["mmrv"] >= 0


def test_family_is_distinct_and_deterministic():
    names = [p.name for p in FAMILY]
    assert len(set(names)) == len(names) >= 6
    assert len({tuple(sorted(p.as_dict().items() - {("name", p.name)})) for p in FAMILY}) == len(FAMILY)
    state = dict(tcp_p=[0.45, -0.21, 0.96], tcp_q=[0.16, -0.6, 0.78, -0.03], obj_p=[-0.32, 0.03, 0.90],
                 obj_q=[0.7071, 0, 0, 0.7071], base_p=[0.35, 0.2, 0.079], base_q=[0, 0, 0, 1], fingers=[0, 0])
    for params in FAMILY:
        a, b = GraspPolicy(params), GraspPolicy(params)
        assert np.array_equal(a.act(state), b.act(state))


def test_grasp_point_offsets_follow_the_can():
    # a laid-vertically can (axis along world -x): "along" moves the point along world x, i.e. base x (the robot
    # faces -x); at the base the object is at (0.67, 0.17)
    state = dict(obj_p=[-0.32, 0.03, 0.90], obj_q=[0.7071068, 0, 0, 0.7071068], base_p=[0.35, 0.2, 0.079],
                 base_q=[0, 0, 0, 1])
    exact = grasp_point_at_base(state, FAMILY[0])
    np.testing.assert_allclose(exact, [0.67, 0.17, 0.821], atol=1e-6)
    along = grasp_point_at_base(state, next(p for p in FAMILY if p.along == 0.035))
    across = grasp_point_at_base(state, next(p for p in FAMILY if p.across == 0.035))
    assert np.isclose(np.linalg.norm(along - exact), 0.035) and abs((along - exact)[1]) < 1e-6
    assert np.isclose(np.linalg.norm(across - exact), 0.035) and abs((across - exact)[0]) < 1e-6


def test_the_command_compares_saved_outcomes_without_a_simulator(tmp_path, capsys):
    import json

    from fidelity import closed_loop

    grid = closed_loop.grid_episodes(["exact", "high_2cm"])
    reference = [dict(e, success=k % 3 != 0) for k, e in enumerate(grid)]
    ours = [dict(e, success=k % 3 != 0 or k == 3) for k, e in enumerate(grid)]
    (tmp_path / "ref.json").write_text(json.dumps(dict(episodes=reference)))
    (tmp_path / "ours.json").write_text(json.dumps(dict(episodes=ours)))
    args = ["--reference", str(tmp_path / "ref.json"), "--ours", str(tmp_path / "ours.json")]
    assert closed_loop.main(args + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 150 and out["same_label"] == 149
    assert {tuple(r["setting"]) for r in out["table"]} == {(p, o) for p in ("exact", "high_2cm")
                                                            for o in closed_loop.ORIENTATIONS}
    assert closed_loop.main(args) == 0
    assert "Pearson r" in capsys.readouterr().out
