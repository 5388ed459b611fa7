"""The OOD targets grasped in SIMPLER's engine and here (``tests/data/simpler_ood_grasps.json``).

The policy family of ``fidelity/policy_family.py`` grasped the pear, mustard bottle and tomato soup can, alone, in
SIMPLER's own env (ood-bench's prepared hulls, visual mesh and density loaded through SIMPLER's custom-object path);
here SIMPLER's actions are replayed open loop and the same policies rerun closed loop on a CI-sized subset.
``python -m fidelity.ood_grasps`` prints the whole comparison.
"""

from __future__ import annotations

import json

import pytest

from fidelity import ood_grasps

RECORDING = json.loads(ood_grasps.REFERENCE.read_text())["episodes"]


def test_the_recording_is_the_family_on_every_target_at_the_single_suites_positions():
    recorded = [(e["target"], e["policy"], tuple(e["xy"]), tuple(e["quat"])) for e in RECORDING]
    asked = [(r["target"], r["policy"], tuple(r["xy"]), tuple(r["quat"])) for r in ood_grasps.requests()]
    assert recorded == asked
    assert {e["target"] for e in RECORDING} == set(ood_grasps.TARGETS)
    for e in RECORDING:
        assert len(e["actions"]) == 80 and len(e["steps"]) == 81


def test_the_hulls_are_one_object_each_in_simplers_collision_file(tmp_path):
    a, b = tmp_path / "a.obj", tmp_path / "b.obj"
    a.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n")
    b.write_text("v 5 0 0\nv 6 0 0\nv 5 1 0\nf 1//1 2//2 3//3\n")
    merged = ood_grasps.merge_hulls([a, b]).splitlines()
    assert [line for line in merged if line.startswith("o ")] == ["o hull_0", "o hull_1"]
    assert merged[-1] == "f 5 6 7"  # b's vertices follow a's four


MAX_OBJECT_HELD_MM = 35.0  # the pear while SIMPLER holds it, replayed (measured at most 27.5 mm over the 15 episodes)


def centre_episodes(target: str) -> list[dict]:
    """The target's episodes at the single suite's centre position, one per policy."""
    return [e for e in RECORDING if e["target"] == target and tuple(e["xy"]) == (-0.235, 0.2)]


def check_agreement(rows: list[dict]) -> None:
    for r in rows:
        where = f"{r['target']}/{r['policy']} at {r['xy']}"
        assert r["replay"]["success"] == r["simpler_success"], f"{where}: replayed"
        assert r["closed_loop"]["success"] == r["simpler_success"], f"{where}: closed loop"
        if r["simpler_held_at_end"]:
            assert r["replay"]["held_at_end"], f"{where}: dropped where SIMPLER holds"


@pytest.mark.slow
def test_the_pear_is_grasped_as_in_simplers_engine_open_and_closed_loop():
    rows = ood_grasps.compare(centre_episodes("pear"))
    check_agreement(rows)
    for r in rows:
        assert r["replay"]["max_obj_held_mm"] <= MAX_OBJECT_HELD_MM, r


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="off-centre and high grasps of the mustard bottle and the tomato soup can hold "
                                       "here where SIMPLER's slip (docs/fidelity.md, the OOD targets grasped); "
                                       "turns red once they agree")
def test_the_bottle_and_the_soup_can_are_grasped_as_in_simplers_engine():
    check_agreement(ood_grasps.compare(centre_episodes("mustard_bottle") + centre_episodes("tomato_soup_can")))


DISTRACTOR_RECORDING = json.loads(ood_grasps.REFERENCES["distractor"].read_text())["episodes"]


def test_the_distractor_recording_is_the_family_in_the_suites_episodes():
    def key(e):
        return e["episode_id"], e["policy"], e["target"], tuple(e["xy"]), json.dumps(e["distractors"])

    assert [key(e) for e in DISTRACTOR_RECORDING] == [key(r) for r in ood_grasps.requests(suite="distractor")]
    for e in DISTRACTOR_RECORDING:
        assert set(e["distractors_settled"]) == {d["id"] for d in e["distractors"]}
        assert len(e["actions"]) == 80 and len(e["steps"]) == 81


# where SIMPLER's settle leaves each object, ours within (mm, xy): the targets as alone (docs: where a dropped object
# lands; measured pear 2.1-3.1, tomato soup can 5.0-5.1, mustard bottle 0.1), every distractor within 2 (measured
# at most 1.3 over the 61 placements)
SETTLED_WITHIN_MM = {"pear": 4.0, "tomato_soup_can": 6.0, "mustard_bottle": 1.0, "distractor": 2.0}


@pytest.mark.slow
def test_every_object_among_distractors_comes_to_rest_where_simplers_does():
    from ood_bench.sim.env import PickEnv

    episodes = list({e["episode_id"]: e for e in DISTRACTOR_RECORDING}.values())
    env = PickEnv(obs_mode="none")
    try:
        for e in episodes:
            env.reset(options={"episode": ood_grasps.episode_spec(e)})
            for object_id, mm in ood_grasps.settled_offsets_mm(env, e).items():
                bound = SETTLED_WITHIN_MM[object_id if object_id == e["target"] else "distractor"]
                assert mm <= bound, f"{e['episode_id']}: {object_id} rests {mm:.1f} mm from SIMPLER's"
    finally:
        env.close()


def test_the_summary_gives_simplers_two_figures_over_the_target_policy_rates():
    def row(target, policy, simpler, ours):
        replay = dict(success=ours, held_at_end=ours, max_obj_held_mm=1.0, settled_mm={target: 0.5})
        return dict(target=target, policy=policy, xy=[0, 0], simpler_success=simpler, simpler_held_at_end=simpler,
                    replay=replay, closed_loop=dict(success=ours))

    # SIMPLER: pear 2/2, bottle 1/2, soup can 0/2; ours the same order, and then the bottle and the soup can swapped
    labels = [("pear", [True, True]), ("mustard_bottle", [True, False]), ("tomato_soup_can", [False, False])]
    same = [row(t, "exact", s, s) for t, ss in labels for s in ss]
    s = ood_grasps.summary(same)
    assert s["closed_loop_agreement"] == s["replay_agreement"] == dict(pearson=1.0, mmrv=0.0)
    swapped = [row(t, "exact", s, o) for (t, ss), (_, os_) in zip(labels, [labels[0], labels[2], labels[1]])
               for s, o in zip(ss, os_)]
    s = ood_grasps.summary(swapped)
    assert s["closed_loop_agreement"]["mmrv"] == pytest.approx((0 + 0.5 + 0.5) / 3, abs=1e-3)
    assert s["closed_loop_agreement"]["pearson"] < 0.6
