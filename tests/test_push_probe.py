"""A robot-free contact probe against SIMPLER: a heavy sphere pushes a lying coke can at its bottom face.

``tests/data/simpler_push.json`` has the same pushes recorded in SIMPLER's env (PhysX 4.1). Pushed off its
axis, SIMPLER's can slides straight on; in PhysX 5.3's TGS solver, which this project runs as SIMPLER does, it
turns and slides sideways, because that solver clamps the two friction directions of an anchor together (a
circle) where PhysX 4.1 and PhysX 5.3's PGS solver clamp each direction on its own (docs: fidelity page, fix 8).
The PGS run proves the cause; the TGS run with PhysX 4.1's rows across the slide brought back
(``ood_bench/sim/slide_friction.py``, not yet the default) is checked against SIMPLER's, and the bare TGS run
(the benchmark's) is the expected failure.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fidelity import push_probe

REFERENCE = push_probe.load_push_reference()
ROOT = Path(__file__).resolve().parent.parent
# along the push and sideways (mm), the turn of the can's axis (deg)
ALONG_MM, SIDEWAYS_MM, YAW_DEG = 1.0, 1.0, 0.5
# with the rows across the slide emulated the can keeps some sideways drift, set at the impact (it rolls there,
# and a row at the contact turns a roll into a slide): 1.0-1.6 mm here against SIMPLER's 0.1-0.6
EMULATED_SIDEWAYS_MM = 2.0


def assert_moves_as_simplers(results, sideways_mm=SIDEWAYS_MM):
    for name, ref in REFERENCE["cases"].items():
        ours = results[name]
        (dx, dy, _), (rx, ry, _) = ours["displacement_mm"], ref["displacement_mm"]
        assert abs(dx - rx) <= ALONG_MM, f"{name}: along the push {dx} mm, SIMPLER {rx}"
        assert abs(dy - ry) <= sideways_mm, f"{name}: sideways {dy} mm, SIMPLER {ry}"
        assert abs(ours["axis_yaw_deg"] - ref["axis_yaw_deg"]) <= YAW_DEG, \
            f"{name}: axis turned {ours['axis_yaw_deg']} deg, SIMPLER {ref['axis_yaw_deg']}"


def _push(**sim_config):
    from ood_bench.sim.env import PickEnv

    env = PickEnv(obs_mode="state_dict", sim_config=sim_config)
    try:
        return push_probe.push_lying_can(env, REFERENCE)
    finally:
        env.close()


@pytest.mark.slow
def test_pushed_can_moves_as_simplers_with_per_direction_friction():
    assert_moves_as_simplers(_push(scene_config=dict(enable_tgs=False)))


@pytest.mark.slow
def test_pushed_can_moves_as_simplers_with_the_rows_across_the_slide(monkeypatch):
    from ood_bench.sim import env as env_module

    monkeypatch.setattr(env_module, "SLIDE_FRICTION", True)
    assert_moves_as_simplers(_push(), sideways_mm=EMULATED_SIDEWAYS_MM)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="PhysX 5.3 TGS clamps an anchor's two friction directions together; "
                                        "SIMPLER's PhysX 4.1 clamps each alone (docs/fidelity.md, fix 8)")
def test_pushed_can_moves_as_simplers_in_bare_tgs():
    assert_moves_as_simplers(_push(), sideways_mm=EMULATED_SIDEWAYS_MM)


def test_axis_yaw_follows_the_can_axis_about_the_vertical():
    assert push_probe.axis_yaw_deg([1, 0, 0, 0]) == pytest.approx(90.0)  # the mesh's axis is its y
    quarter_turn = [np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]
    assert abs(push_probe.axis_yaw_deg(quarter_turn)) == pytest.approx(180.0)  # now along -x
    tilted = [np.cos(0.3), np.sin(0.3), 0, 0]  # a turn about x tilts the axis, it stays above +y
    assert push_probe.axis_yaw_deg(tilted) == pytest.approx(90.0)


@pytest.mark.slow
def test_replay_script_prints_the_push_probe_beside_simplers():
    done = subprocess.run([sys.executable, "-m", "fidelity.push_probe", "--json"], capture_output=True, text=True,
                          check=True, cwd=ROOT)
    report = json.loads(done.stdout)
    assert set(report) == set(REFERENCE["cases"])
    for name, row in report.items():
        assert row["simpler"]["displacement_mm"] == REFERENCE["cases"][name]["displacement_mm"]
        assert row["ours"]["displacement_mm"][0] < -5  # the sphere pushed the can along -x
