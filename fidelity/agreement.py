"""How well one env's policy rates agree with a reference env's: SIMPLER's two figures, and episode labels.

SIMPLER validates its simulator by how well simulated success rates rank real policies (Li et al. 2024,
``simpler_env/utils/metrics.py``): the Pearson correlation of the two rate vectors and the *mean maximum rank
violation* (MMRV). Here the reference is SIMPLER's own env and the candidate ours; the definitions are the same
(written anew, not copied):

- Pearson r: ``sum(a' b') / (sqrt(sum(a'^2) sum(b'^2)) + 1e-8)`` with ``a' = a - mean(a)``; 1 where the two
  centred vectors are identical (so two constant, equal vectors count as perfect).
- MMRV: for each policy ``i``, the largest ``|ref_i - ref_j|`` over the policies ``j`` the two envs order
  differently (``(ours_i > ours_j) != (ref_i > ref_j)``, strict comparisons: a tie on one side and an order on
  the other is a violation), 0 where there is none; the mean over ``i``. In the units of the rates (0..1).

Pure numpy, no simulator: unit-tested in ``tests/test_agreement.py``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def pearson(ours: Sequence[float], reference: Sequence[float]) -> float:
    a, b = np.asarray(ours, dtype=np.float64), np.asarray(reference, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError("pearson: two 1-D sequences of the same length")
    a, b = a - a.mean(), b - b.mean()
    if np.all(a == b):
        return 1.0
    return float(np.sum(a * b) / (np.sqrt(np.sum(a * a) * np.sum(b * b)) + 1e-8))


def mmrv(ours: Sequence[float], reference: Sequence[float]) -> float:
    a, b = np.asarray(ours, dtype=np.float64), np.asarray(reference, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError("mmrv: two 1-D sequences of the same length")
    if a.size == 0:
        return 0.0
    violated = (a[:, None] > a[None, :]) != (b[:, None] > b[None, :])
    gaps = np.where(violated, np.abs(b[:, None] - b[None, :]), 0.0)
    return float(gaps.max(axis=1).mean())


def key_of(episode: dict) -> tuple:
    """An episode's identity across the two envs: policy, orientation, initial xy (rounded to 0.1 mm)."""
    return (episode["policy"], episode["orientation"], tuple(round(float(v), 4) for v in episode["xy"]))


def pair_episodes(ours: list[dict], reference: list[dict]) -> list[tuple[dict, dict]]:
    """(ours, reference) for every episode both have, in the reference's order."""
    mine = {key_of(e): e for e in ours}
    return [(mine[key_of(r)], r) for r in reference if key_of(r) in mine]


def rate_table(pairs: list[tuple[dict, dict]], setting=lambda e: (e["policy"], e["orientation"])) -> list[dict]:
    """One row per setting (default: (policy, orientation)): episodes, both success counts, their difference
    (ours - reference) and how many episodes have the same success label."""
    rows: dict = {}
    for ours, ref in pairs:
        row = rows.setdefault(setting(ref), dict(setting=setting(ref), n=0, reference=0, ours=0, same_label=0))
        row["n"] += 1
        row["reference"] += bool(ref["success"])
        row["ours"] += bool(ours["success"])
        row["same_label"] += bool(ref["success"]) == bool(ours["success"])
    for row in rows.values():
        row["difference"] = row["ours"] - row["reference"]
    return list(rows.values())


def summary(pairs: list[tuple[dict, dict]], tolerance: int = 2) -> dict:
    """The table, Pearson r and MMRV over its rates (ours vs the reference), the labels that agree, and the rows
    whose counts differ by more than ``tolerance`` (issue 22's acceptance: 2 of 25)."""
    table = rate_table(pairs)
    ours = [r["ours"] / r["n"] for r in table]
    reference = [r["reference"] / r["n"] for r in table]
    return dict(table=table, pearson_r=pearson(ours, reference) if len(table) > 1 else float("nan"),
                mmrv=mmrv(ours, reference), same_label=sum(r["same_label"] for r in table),
                episodes=sum(r["n"] for r in table),
                over_tolerance=[r["setting"] for r in table if abs(r["difference"]) > tolerance])
