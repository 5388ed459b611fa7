"""The fingers' squeeze against SIMPLER's recorded gripper states (``fidelity/squeeze.py``).

``tests/data/simpler_gripper_states.json``: SIMPLER's env replaying the reference coke-can episodes and the OOD
single-suite grasps, its gripper state after every step. The coke can is squeezed as in SIMPLER's env; the tomato
soup can about twice as hard (an expected failure until it is not), because SIMPLER plans a pressing finger from the
velocity PhysX 4.1 reports, and that is small on the heavier YCB targets; replayed with SIMPLER's velocities, the soup
can grasped 1.5 cm off its axis slips out as in SIMPLER's env.
"""

import json
import sys

import numpy as np
import pytest

from fidelity import ood_grasps, replay, squeeze

RECORDED = squeeze.load()


def test_the_recording_is_every_reference_replay_and_ood_grasp_step_by_step():
    asked = {r["name"]: r for r in squeeze.requests()}
    assert set(RECORDED) == set(asked)
    assert len(asked) == sum(len(v) for v in replay.load_traces(None)["episodes"].values()) + len(
        json.loads(ood_grasps.REFERENCE.read_text())["episodes"])
    for name, steps in RECORDED.items():
        assert len(steps) == len(asked[name]["actions"])
        for step in steps:
            assert all(len(step[k]) == 2 for k in ("q", "v", "target", "velocity_target", "impulse"))
            assert np.all(np.isfinite(step["v"])) and min(step["impulse"]) >= 0.0


def _steps(lead_theirs, lead_ours, impulse_theirs, impulse_ours, grasped=(True, True)):
    theirs = [dict(q=[0.5, 0.5], target=[0.5 + lead_theirs] * 2, impulse=[impulse_theirs] * 2, v=[0.2, 0.4],
                   grasped=grasped[0])]
    ours = [dict(q=[0.5, 0.5], target=[0.5 + lead_ours] * 2, impulse=[impulse_ours] * 2, grasped=grasped[1])]
    return theirs, ours


def test_the_squeeze_is_compared_over_the_steps_both_envs_grasp():
    a_theirs, a_ours = _steps(0.2, 0.3, 16.0, 32.0)
    b_theirs, b_ours = _steps(0.9, 0.9, 99.0, 99.0, grasped=(True, False))  # not counted
    rows = squeeze.squeeze_by_object({"can/x/00": a_theirs + b_theirs}, {"can/x/00": dict(steps=a_ours + b_ours)})
    (row,) = rows
    assert row["object"] == "can" and row["samples"] == 2
    assert row["simpler_lead"] == pytest.approx(0.2) and row["lead"] == pytest.approx(0.3)
    assert row["impulse"] / row["simpler_impulse"] == pytest.approx(2.0)
    assert row["simpler_velocity"] == pytest.approx(0.3)


def test_recording_at_other_solver_settings_asks_simplers_side_for_them(tmp_path):
    # a stand-in for SIMPLER's python (called as PYTHON -m MODULE REQUEST OUT): answers with what it was asked for
    answer = tmp_path / "answer.py"
    answer.write_text("import json, sys\n"
                      "asked = json.load(open(sys.argv[-2]))\n"
                      "answer = dict(episodes=[], asked=asked['solver'], n=len(asked['episodes']))\n"
                      "json.dump(answer, open(sys.argv[-1], 'w'))\n")
    fake = tmp_path / "simpler-python"
    fake.write_text(f'#!/bin/sh\nexec {sys.executable} {answer} "$@"\n')
    fake.chmod(0o755)
    out = squeeze.record(str(fake), tmp_path / "other.json", {"solver_iterations": 100})
    data = json.loads(out.read_text())
    assert data["asked"] == data["solver"] == {"solver_iterations": 100}
    assert data["n"] == len(squeeze.requests()) and "solver_iterations" in data["note"]


@pytest.mark.parametrize("argv", [
    ["record", "--simpler-python", "python", "--solver-iterations", "0", "--out", "x.json"],
    ["record", "--simpler-python", "python", "--solver-iterations", "100"],  # would overwrite SIMPLER's own recording
    ["record", "--simpler-python", "python", "--solver-iterations", "100", "--out", str(squeeze.REFERENCE)],
    ["--solver-iterations", "0"],
])
def test_bad_solver_settings_are_one_line_and_exit_status_2(argv, capsys):
    with pytest.raises(SystemExit) as stop:
        squeeze.main(argv)
    assert stop.value.code == 2 and len(capsys.readouterr().err.strip().splitlines()) == 1


def _replayed(names, simpler_velocity=False):
    from ood_bench.sim.env import PickEnv

    asked = {r["name"]: r for r in squeeze.requests()}
    env = PickEnv(obs_mode="none")
    try:
        return {n: squeeze.replay_here(env, asked[n], RECORDED[n] if simpler_velocity else None) for n in names}
    finally:
        env.close()


def _ratios(ours):
    return {r["object"]: r["impulse"] / r["simpler_impulse"] for r in squeeze.squeeze_by_object(RECORDED, ours)}


@pytest.mark.slow
def test_the_coke_can_is_squeezed_as_in_simplers_env():
    ratios = _ratios(_replayed(["horizontal/00", "vertical/00", "standing/00"]))
    assert set(ratios) == {"horizontal", "vertical", "standing"}
    for name, ratio in ratios.items():
        assert 0.8 <= ratio <= 1.25, (name, ratio)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the soup can is squeezed about twice as hard as in SIMPLER's env "
                                       "(SIMPLER plans from PhysX 4.1's small reported finger velocity; issue 22)")
def test_the_tomato_soup_can_is_squeezed_as_in_simplers_env():
    ratio = _ratios(_replayed(["tomato_soup_can/exact/32"]))["tomato_soup_can"]
    assert 0.8 <= ratio <= 1.25, ratio


@pytest.mark.slow
def test_with_simplers_finger_velocity_the_soup_can_grasped_off_its_axis_slips_as_in_simplers_env():
    name = "tomato_soup_can/across_1.5cm/37"  # the suite's centre position; SIMPLER's env drops it
    assert not json.loads(ood_grasps.REFERENCE.read_text())["episodes"][37]["success"]
    assert _replayed([name])[name]["success"]  # the port's own plan start: held and lifted
    assert not _replayed([name], simpler_velocity=True)[name]["success"]


def test_held_at_the_end_is_counted_per_object_against_the_recording():
    recorded = {"can/x/00": [dict(grasped=True)], "can/x/01": [dict(grasped=False)], "pear/y/02": [dict(grasped=True)]}
    ours = {"can/x/00": dict(held_at_end=True), "can/x/01": dict(held_at_end=True), "pear/y/02": dict(held_at_end=True)}
    assert squeeze.held_as_recorded(recorded, ours) == {"can": (1, 2), "pear": (1, 1)}
