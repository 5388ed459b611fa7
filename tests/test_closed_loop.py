"""Closed loop, the same policy gets SIMPLER's outcome: a CI-sized subset of the policy family against SIMPLER's env.

``tests/data/simpler_closed_loop.json`` holds the outcomes of ``fidelity/policy_family.py`` run closed loop in
SIMPLER's own env (ManiSkill2_real2sim on SAPIEN 2.2.2; ``fidelity/simpler/closed_loop.py``) on SIMPLER's 5x5
coke-can grid in three orientations. The slow test reruns a few of those episodes here and checks the labels;
``python -m fidelity.closed_loop`` runs all of them and prints the table (docs: fidelity page).
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from fidelity import closed_loop
from fidelity.policy_family import BY_NAME, FAMILY

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = closed_loop.load_reference()

# (policy, orientation, grid index 0-24: x outer, y inner): the settings whose labels are mixed in SIMPLER's env or
# differ most here, at fixed grid positions (0, 12, 20: a near, the middle and a far corner of the grid)
SETTINGS = [("exact", "vertical"), ("across_3.5cm", "horizontal"), ("across_3.5cm", "standing"),
            ("across_1.5cm", "standing")]
SUBSET = [(policy, orientation, index) for policy, orientation in SETTINGS for index in (0, 12, 20)]
# Today 8 of these 12 get SIMPLER's label (exact vertical 2 of 3, across_3.5cm horizontal 2, across_3.5cm standing 1,
# across_1.5cm standing 3; the whole family: docs/fidelity.md, closed loop), and one episode more may differ (another
# machine's floating point). Two of the across_3.5cm standing episodes here lift the can where SIMPLER's does not
# (SIMPLER 2 of 25 there, ours 25): the test pins that difference, it does not excuse it.
SUBSET_AGREES = 8
MIN_SAME_LABEL = SUBSET_AGREES - 1


def reference_episode(policy: str, orientation: str, index: int) -> dict:
    rows = [e for e in REFERENCE["episodes"] if e["policy"] == policy and e["orientation"] == orientation]
    return rows[index]


def test_the_recording_is_of_this_family_on_simplers_grid():
    assert set(REFERENCE["family"]) <= set(BY_NAME), "a policy recorded in SIMPLER's env is gone from the family"
    for name, params in REFERENCE["family"].items():
        assert params == BY_NAME[name].as_dict(), f"{name} changed since SIMPLER's run: record it again"
    for name in REFERENCE["family"]:
        for orientation in closed_loop.ORIENTATIONS:
            rows = [e for e in REFERENCE["episodes"] if e["policy"] == name and e["orientation"] == orientation]
            expected = [e["xy"] for e in closed_loop.grid_episodes([name], [orientation])]
            # the whole grid in SIMPLER's order, or not recorded (yet)
            assert not rows or np.allclose([r["xy"] for r in rows], expected, atol=1e-9), (name, orientation)
    assert len(FAMILY) >= 6


@pytest.mark.parametrize("path", ["fidelity/policy_family.py", "fidelity/simpler/closed_loop.py"])
def test_the_policies_import_nothing_but_numpy(path):
    """SIMPLER's venv runs them: no ood_bench, SAPIEN 3 or ManiSkill 3 at module level."""
    allowed = {"__future__", "dataclasses", "numpy", "argparse", "json", "sys", "time", "pathlib", "fidelity"}
    tree = ast.parse((ROOT / path).read_text())
    top = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
    names = {a.name.split(".")[0] for n in top if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module.split(".")[0] for n in top if isinstance(n, ast.ImportFrom)}
    assert names <= allowed, names - allowed
    modules = {n.module for n in top if isinstance(n, ast.ImportFrom) and n.module.startswith("fidelity")}
    assert modules <= {"fidelity.policy_family"}


@pytest.mark.slow
def test_a_subset_of_the_family_gets_simplers_labels():
    reference = [reference_episode(*k) for k in SUBSET]
    ours = closed_loop.run_here(reference)
    same = [o["success"] == r["success"] for o, r in zip(ours, reference)]
    report = "; ".join(f"{k[0]}/{k[1]}/{k[2]}: SIMPLER {r['success']} ours {o['success']}"
                       for k, o, r in zip(SUBSET, ours, reference) if o["success"] != r["success"])
    assert sum(same) >= MIN_SAME_LABEL, report


def test_select_takes_every_kth_grid_position():
    rows = closed_loop.select(REFERENCE["episodes"], ["exact"], ["vertical"], every=3)
    grid = [e["xy"] for e in REFERENCE["episodes"] if e["policy"] == "exact" and e["orientation"] == "vertical"]
    assert [r["xy"] for r in rows] == grid[::3]
    assert len(closed_loop.select(REFERENCE["episodes"], ["exact"], ["vertical"], limit=2, every=3)) == 2


@pytest.mark.parametrize("relative", [False, True])
def test_simplers_side_at_other_solver_settings_refuses_the_shipped_recording(relative, capsys):
    import os

    from fidelity.simpler import closed_loop as simpler_side

    out = os.path.relpath(simpler_side.DEFAULT_OUT) if relative else None
    before = simpler_side.DEFAULT_OUT.read_bytes()
    argv = ["--solver-iterations", "8"] + ([] if out is None else ["--out", out])
    assert simpler_side.main(argv) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert simpler_side.DEFAULT_OUT.read_bytes() == before
