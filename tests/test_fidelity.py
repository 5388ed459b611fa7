"""The same actions give SIMPLER's outcome: replays of action sequences recorded in SIMPLER's own env.

The recordings (tests/data/simpler_traces.json, recorded in SIMPLER's env, and
tests/data/simpler_traces_validation.json, recorded for this project with other grasp parameters and random
action sequences) hold SIMPLER's TCP, fingers and object after every control step. Tolerances are the
grasp-fidelity acceptance criteria: closing on nothing and random sequences within 3 mm / 0.01 rad (TCP)
and 0.03 rad (fingers) at every step; a scripted grasp gives SIMPLER's success label, keeps the object
within 10 mm of SIMPLER's while SIMPLER's is grasped (a lying horizontal can over the whole episode; a
standing or vertical one until an arm joint nears its limit, after which the offset the closing fingers gave
the arm grows, README "What is still different"), and still holds it at the last step wherever SIMPLER's does.
In the holds (grasp, lift, hold still) the can stays in the hand wherever SIMPLER's does and the hand holds
still as SIMPLER's does.
``python -m fidelity.replay`` replays all of them and prints the summary.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fidelity.replay as simpler_replay
from ood_bench.benchmark.rotations import quat_angle

REFERENCE = simpler_replay.load_traces("reference")
VALIDATION = simpler_replay.load_traces("validation")
TCP_MM, TCP_RAD, FINGER_RAD, OBJECT_MM = 3.0, 0.01, 0.03, 10.0
# the horizontal can stays within 10 mm over whole episodes; a standing or vertical one, once an arm joint
# reaches its limit, drifts further (README "What is still different"): 24 mm at worst over both sets
OBJECT_MM_AT_JOINT_LIMITS = 25.0

# a spread of positions per orientation (the file's 4x4 grid is x outer, y inner)
EPISODES = [("reference", flag, k) for flag in ("lr_switch", "laid_vertically", "upright") for k in (0, 6, 13)]
EPISODES += [("validation", flag, k) for flag in ("lr_switch", "upright") for k in (2, 9)]
RANDOM = ["random_00", "random_01", "random_03", "random_06"]  # random_00 drives the wrist into its limit
HOLDS = ["lr_switch_00", "laid_vertically_00", "upright_00"]
# SIMPLER's hand creeps at most 0.053 mm per step while holding a can still (all 12 holds), ours 0.051
# (before the arm got its drives' impedance as armature: 0.15-0.31)
CREEP_MM_PER_STEP = 0.1


@pytest.fixture(scope="module")
def state_env():
    from ood_bench.sim.env import PickEnv

    env = PickEnv(obs_mode="state_dict")
    yield env
    env.close()


def assert_follows_simpler(replay, tcp_mm=TCP_MM, tcp_rad=TCP_RAD, finger_rad=FINGER_RAD):
    for step, (ours, ref) in enumerate(zip(replay.ours, replay.simpler), start=1):
        where = f"{replay.name} step {step}"
        assert 1000 * np.linalg.norm(np.subtract(ours.tcp_p, ref["tcp_p"])) <= tcp_mm, f"{where}: TCP position"
        assert quat_angle(ours.tcp_q, ref["tcp_q"]) <= tcp_rad, f"{where}: TCP rotation"
        np.testing.assert_allclose(ours.fingers, ref["fingers"], atol=finger_rad, err_msg=f"{where}: fingers")


@pytest.mark.slow
@pytest.mark.parametrize("name", list(REFERENCE["probes"]))
def test_closing_on_nothing_matches_simpler(state_env, name):
    probe = REFERENCE["probes"][name]
    assert_follows_simpler(simpler_replay.replay(state_env, probe["actions"], "horizontal", simpler_replay.PROBE_XY,
                                           name=name, reference=probe["steps"]))


@pytest.mark.slow
@pytest.mark.parametrize("name", RANDOM)
def test_random_action_sequence_matches_simpler(state_env, name):
    probe = VALIDATION["probes"][name]
    assert_follows_simpler(simpler_replay.replay(state_env, probe["actions"], "horizontal", probe["xy"], name=name,
                                           reference=probe["steps"]))


@pytest.mark.slow
@pytest.mark.parametrize("source,flag,index", EPISODES)
def test_scripted_grasp_matches_simpler(state_env, source, flag, index):
    episode = (REFERENCE if source == "reference" else VALIDATION)["episodes"][flag][index]
    replay = simpler_replay.replay(state_env, episode["actions"], simpler_replay.SIMPLER_ORIENTATIONS[flag], episode["xy"],
                             name=f"{source}/{flag}/{index}", reference=episode["steps"],
                             reference_success=episode["success"])
    errors = replay.errors()
    assert replay.our_success == replay.simpler_success, f"{replay.name}: success label"
    assert errors["obj_mm_before_joint_limit"] <= OBJECT_MM, f"{replay.name}: object while SIMPLER's is grasped"
    whole_episode = OBJECT_MM if flag == "lr_switch" else OBJECT_MM_AT_JOINT_LIMITS
    assert errors["obj_mm_while_grasped"] <= whole_episode, f"{replay.name}: object while SIMPLER's is grasped, limits included"
    if errors["held_at_end_simpler"]:
        assert errors["held_at_end_ours"], f"{replay.name}: SIMPLER still holds the can at the last step"


@pytest.fixture(scope="module")
def holds(state_env):
    replays = {r.name: r for r in simpler_replay.replay_holds(state_env,
                                                              {"holds": {k: VALIDATION["holds"][k] for k in HOLDS}})}
    assert len(replays) == len(HOLDS)
    return replays


@pytest.mark.slow
def test_holds_keep_the_can_wherever_simpler_does(holds):
    for replay in holds.values():
        errors = replay.errors()
        assert errors["held_at_end_ours"] == errors["held_at_end_simpler"], f"{replay.name}: can in the hand at the end"
        assert errors["obj_mm_while_grasped"] <= OBJECT_MM, f"{replay.name}: object while SIMPLER's is grasped"


@pytest.mark.slow
def test_holding_still_the_hand_does_not_creep(holds):
    for replay in holds.values():
        creep = replay.creep()
        assert creep["simpler_creep_mm_per_step"] <= CREEP_MM_PER_STEP
        assert creep["creep_mm_per_step"] <= CREEP_MM_PER_STEP, f"{replay.name}: {creep}"


# ---------------------------------------------------------------- the comparison itself (fast)
def _replay(success, tcp_offset=0.0, held=True, grasped=True, name="horizontal/00"):
    ref = dict(tcp_p=[0.4, 0.0, 0.9], tcp_q=[1.0, 0, 0, 0], fingers=[0.7, 0.7], obj_p=[-0.3, 0.1, 0.95],
               obj_q=[1.0, 0, 0, 0], is_grasped=grasped, success=success)
    ours = simpler_replay.StepState(tcp_p=[0.4 + tcp_offset, 0.0, 0.9], tcp_q=[1.0, 0, 0, 0], fingers=[0.7, 0.72],
                              obj_p=[-0.3 + tcp_offset, 0.1, 0.95], obj_q=[1.0, 0, 0, 0], is_grasped=held,
                              success=success)
    return simpler_replay.Replay(name=name, orientation=name.split("/")[0], xy=(-0.3, 0.1), ours=[ours], simpler=[ref],
                           simpler_success=success, our_success=success if held else not success)


def test_errors_measure_the_worst_step():
    errors = _replay(True, tcp_offset=0.004).errors()
    assert errors["tcp_mm"] == pytest.approx(4.0, abs=1e-6)
    assert errors["obj_mm_while_grasped"] == pytest.approx(4.0, abs=1e-6)
    assert errors["finger_rad"] == pytest.approx(0.02, abs=1e-6)
    assert errors["same_label"] and errors["held_at_end_simpler"] and errors["held_at_end_ours"]


def test_object_error_counts_only_while_simpler_grasps():
    assert _replay(True, tcp_offset=0.05, grasped=False).errors()["obj_mm_while_grasped"] == 0.0


def test_object_error_before_a_joint_limit_stops_at_the_first_step_near_one():
    first, second = _replay(True, tcp_offset=0.002), _replay(True, tcp_offset=0.02)
    second.ours[0].arm_near_limit = True
    first.ours += second.ours
    first.simpler += second.simpler
    errors = first.errors()
    assert errors["obj_mm_before_joint_limit"] == pytest.approx(2.0, abs=1e-6)
    assert errors["obj_mm_while_grasped"] == pytest.approx(20.0, abs=1e-6)


def test_summary_counts_labels_and_holds_per_group():
    replays = [_replay(True), _replay(True, held=False), _replay(False, name="vertical/00")]
    groups = {s.group: s for s in simpler_replay.summarise(replays, group_of=simpler_replay.group_of)}
    assert groups["horizontal"].n == 2 and groups["horizontal"].same_label == 1
    assert groups["horizontal"].held_at_end_simpler == 2 and groups["horizontal"].held_at_end_both == 1
    assert groups["vertical"].simpler_successes == 0
    assert "horizontal" in simpler_replay.format_summaries(list(groups.values()))


def test_creep_is_the_hand_motion_per_step_after_the_first_still_step():
    replay = _replay(True, name="horizontal/00")
    for k in range(1, 5):  # ours moves 1 mm per step in x, SIMPLER 0.1 mm
        step = simpler_replay.StepState(**{**vars(replay.ours[0]), "tcp_p": [0.4 + 0.001 * k, 0.0, 0.9]})
        replay.ours.append(step)
        replay.simpler.append({**replay.simpler[0], "tcp_p": [0.4 + 0.0001 * k, 0.0, 0.9]})
    assert replay.creep() == {}  # not a hold
    replay.hold_from = 1
    creep = replay.creep()
    assert creep["creep_mm_per_step"] == pytest.approx(1.0, abs=1e-6)
    assert creep["simpler_creep_mm_per_step"] == pytest.approx(0.1, abs=1e-6)
    replay.name = "hold/horizontal/00"
    summary = simpler_replay.summarise([replay], group_of=simpler_replay.group_of)[0]
    assert summary.group == "hold horizontal" and summary.worst["creep_mm_per_step"] == pytest.approx(1.0, abs=1e-6)
    assert "creeps" in simpler_replay.format_summaries([summary])


# ---------------------------------------------------------------- the replay command
ROOT = Path(__file__).resolve().parent.parent
REPLAY = [sys.executable, "-m", "fidelity.replay"]  # run from the repository root


def test_replay_script_refuses_unreadable_traces(tmp_path):
    bad = tmp_path / "traces.json"
    bad.write_text("{not json")
    done = subprocess.run([*REPLAY, "--traces", str(bad)], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "cannot read the traces" in done.stderr


@pytest.mark.slow
def test_replay_script_reports_groups_and_the_creep_of_holds():
    done = subprocess.run([*REPLAY, "--traces", "validation", "--no-probes", "--orientation", "horizontal",
                           "--limit", "1", "--json"], capture_output=True, text=True, check=True, cwd=ROOT)
    report = json.loads(done.stdout)
    groups = {g["group"]: g for g in report["groups"]}
    assert set(groups) == {"horizontal", "hold horizontal"} and groups["horizontal"]["n"] == 1
    assert 0 < groups["hold horizontal"]["worst"]["simpler_creep_mm_per_step"] < CREEP_MM_PER_STEP
    assert [r["name"] for r in report["replays"]] == ["horizontal/00", "hold/horizontal/00"]
