"""Episode records -> the paper's tables: Table II (OOD), III (OOD partial success), I (in-domain coke can),
and two paired views: one policy in-domain vs OOD, and two policies on the same episodes.

Every rate is shown with its 95% Wilson interval and its number of episodes, because 36 episodes a cell
tell little. An episode that ended with an error counts as a failure (for every metric) and is counted in
each table's ``errors`` column. A cell with no episodes prints an em dash, never 0. The columns come from
``scenes/suites.yaml`` (``model.py``), the paper's numbers and display names from ``paper.py``.
"""

from __future__ import annotations

import math

import pandas as pd

from ..benchmark import suites
from ..benchmark.errors import UsageError
from ..benchmark.records import BOOL_COLUMNS, clean_records
from .model import Cell, Column, Row, Table, indomain_suites, ood_cells, ood_columns, ood_suites
from .paper import Reference
from .stats import difference_interval, mcnemar_exact, wilson_interval

GRASP_METRICS = {
    "grasped": "the target was grasped at any step (`grasped`)",
    "consecutive_grasp": "the target was grasped for at least 5 consecutive steps at some time (`consecutive_grasp`)",
}


def with_errors(records: pd.DataFrame) -> pd.DataFrame:
    """Clean records with an ``errored`` column, every metric of an errored episode set to False."""
    df = clean_records(records)
    df["errored"] = df["error"] != ""
    for col in BOOL_COLUMNS:
        df[col] = df[col] & ~df["errored"]
    return df


def _rate(frame: pd.DataFrame, metric: str = "success", paper: str | None = None) -> Cell:
    return Cell.rate(int(frame[metric].sum()), len(frame), paper)


def _errors(frame: pd.DataFrame) -> Cell:
    return Cell(float(frame["errored"].sum()), "count")


def _error_note(df: pd.DataFrame) -> list[str]:
    count = int(df["errored"].sum())
    return [f"{count} episode(s) ended with an error; they count as failures (errors column)."] if count else []


def _in(df: pd.DataFrame, suites_in) -> pd.DataFrame:
    return df[df["suite"].isin([s.name for s in suites_in])]


def _average(frame: pd.DataFrame, paper: str | None = None) -> Cell:
    """SIMPLER's in-domain average: the mean of the orientation rates (— unless all of them ran).
    When the orientations have equal n the mean is the pooled rate, and the interval is its Wilson interval;
    otherwise no interval is given."""
    parts = [frame[frame["suite"] == s.name] for s in indomain_suites()]
    if any(len(p) == 0 for p in parts):
        return Cell(paper=paper)
    mean = sum(p["success"].mean() for p in parts) / len(parts)
    k, n = int(sum(p["success"].sum() for p in parts)), sum(len(p) for p in parts)
    if len({len(p) for p in parts}) == 1:
        lo, hi = wilson_interval(k, n)
        return Cell(mean, "rate", n, k, lo, hi, paper)
    return Cell(mean, "rate", n, None, paper=paper)


def _off_grid(ref: Reference, policies: list[str]) -> str | None:
    """Published Table II per-object values that are not a multiple of 1/n for the cell's n episodes."""
    found, sizes = [], set()
    for cell in ood_cells():
        n = suites.episodes_per_target(cell.suite)
        grid = {f"{k / n:.3f}" for k in range(n + 1)}
        for p in policies:
            row = ref.paper_row("II", p)
            if row and row.get(cell.key) and f"{float(row[cell.key]):.3f}" not in grid:
                found.append(f"{row['paper_label']} {cell.label} {row[cell.key]}")
                sizes.add(n)
    if not found:
        return None
    n = "/".join(str(s) for s in sorted(sizes))
    return (f"Published values that are not a multiple of 1/{n} although each cell has {n} episodes, "
            f"shown as published: {'; '.join(found)}.")


def ood_table(records: pd.DataFrame, ref: Reference | None = None) -> Table:
    """Table II: OOD success rate per object and setting, pooled per setting and in total."""
    ref = ref or Reference.load()
    ood = _in(with_errors(records), ood_suites())
    policies = ref.order(ood["policy"])
    rows = []
    for policy in policies:
        g = ood[ood["policy"] == policy]
        paper = ref.paper_row("II", policy) or {}
        cells = {c.key: _rate(g[(g["suite"] == c.suite) & (g["target"] == c.target)], paper=paper.get(c.key))
                 for c in ood_cells()}
        cells.update({s.name: _rate(g[g["suite"] == s.name], paper=paper.get(s.name)) for s in ood_suites()})
        cells["total"] = _rate(g, paper=paper.get("total"))
        cells["errors"] = _errors(g)
        rows.append(Row(policy, ref.name(policy), cells))
    off_grid = _off_grid(ref, policies)
    pooled = " / ".join(s.label for s in ood_suites())
    return Table(
        "II", "Table II. OOD success rate (success = lift)",
        f"Rate [95% Wilson interval] n=episodes. {pooled} pool the episodes of that setting, total pools "
        "all OOD episodes. Errored episodes count as failures.",
        ood_columns() + [Column("errors", "errors")], rows, notes=_error_note(ood),
        paper_notes=ref.notes("II", policies) + ([off_grid] if off_grid else []),
    )


def partial_table(records: pd.DataFrame, ref: Reference | None = None, grasp_metric: str = "grasped") -> Table:
    """Table III: OOD partial success, lift (= success) and grasp, pooled over all OOD episodes."""
    if grasp_metric not in GRASP_METRICS:
        raise UsageError(f"grasp_metric must be one of {', '.join(GRASP_METRICS)}, got {grasp_metric!r}")
    ref = ref or Reference.load()
    ood = _in(with_errors(records), ood_suites())
    grasp_key = f"grasp_{grasp_metric}"
    columns = [Column("lift", "lift"), Column(grasp_key, "grasp"), Column("errors", "errors")]
    policies = ref.order(ood["policy"])
    rows = []
    for policy in policies:
        g = ood[ood["policy"] == policy]
        paper = ref.paper_row("III", policy) or {}
        rows.append(Row(policy, ref.name(policy), {
            "lift": _rate(g, "success", paper.get("lift")),
            grasp_key: _rate(g, grasp_metric, paper.get("grasp")),
            "errors": _errors(g),
        }))
    return Table(
        "III", "Table III. OOD partial success",
        f"Pooled over all OOD episodes. lift = success; grasp = {GRASP_METRICS[grasp_metric]}. "
        "Rate [95% Wilson interval] n=episodes; errored episodes count as failures.",
        columns, rows, notes=_error_note(ood), paper_notes=ref.notes("III", policies),
    )


def indomain_table(records: pd.DataFrame, ref: Reference | None = None) -> Table:
    """Table I: in-domain coke can per orientation, and SIMPLER's average over the orientations."""
    ref = ref or Reference.load()
    ind = _in(with_errors(records), indomain_suites())
    columns = [Column(s.name, s.label) for s in indomain_suites()]
    columns += [Column("average", "average"), Column("errors", "errors")]
    policies = ref.order(ind["policy"])
    rows = []
    for policy in policies:
        g = ind[ind["policy"] == policy]
        paper = ref.paper_row("I", policy) or {}
        cells = {s.name: _rate(g[g["suite"] == s.name], paper=paper.get(s.name)) for s in indomain_suites()}
        cells["average"] = _average(g, paper.get("average"))
        cells["errors"] = _errors(g)
        rows.append(Row(policy, ref.name(policy), cells))
    return Table(
        "I", "Table I. In-domain pick coke can (visual matching)",
        "Rate [95% Wilson interval] n=episodes. average = mean of the orientation rates, as SIMPLER's "
        "metrics script computes it (— unless all of them were run); its interval is the Wilson interval of "
        "the pooled episodes, given only when the orientations have equal n (the mean then equals the pooled "
        "rate). Errored episodes count as failures.",
        columns, rows, notes=_error_note(ind), paper_notes=ref.notes("I", policies),
    )


def paired_indomain_ood(records: pd.DataFrame, ref: Reference | None = None) -> Table:
    """Each policy with both kinds of records: in-domain (Table I average) vs OOD (Table II total)."""
    ref = ref or Reference.load()
    df = with_errors(records)
    ind, ood = _in(df, indomain_suites()), _in(df, ood_suites())
    policies = [p for p in ref.order(ind["policy"]) if p in set(ood["policy"])]
    columns = [Column("in_domain", "in-domain (Table I average)"), Column("ood", "OOD (Table II total)"),
               Column("diff", "OOD - in-domain")]
    rows = []
    for policy in policies:
        paper_i, paper_ii = ref.paper_row("I", policy), ref.paper_row("II", policy)
        a = _average(ind[ind["policy"] == policy], paper_i["average"] if paper_i else None)
        b = _rate(ood[ood["policy"] == policy], paper=paper_ii["total"] if paper_ii else None)
        paper_diff = f"{float(b.paper) - float(a.paper):+.3f}" if a.paper and b.paper else None
        if a.value is None:
            diff = Cell(kind="diff", paper=paper_diff)
        else:
            lo, hi = (difference_interval(b.value, (b.lo, b.hi), a.value, (a.lo, a.hi))
                      if not math.isnan(a.lo) else (math.nan, math.nan))
            diff = Cell(b.value - a.value, "diff", lo=lo, hi=hi, paper=paper_diff)
        rows.append(Row(policy, ref.name(policy), {"in_domain": a, "ood": b, "diff": diff}))
    notes = ["Policies with both in-domain and OOD records. The interval of the difference is Newcombe's "
             "score interval for two independent proportions (given when the in-domain average has one)."]
    paper_notes = ["(paper x): Dey et al. 2024, arXiv 2409.15250, Table I average and Table II total, as "
                   "published; for the difference, computed from those two values."]
    return Table("in-domain-vs-ood", "In-domain vs OOD, same policy",
                 "in-domain = Table I average over the orientations; OOD = Table II total.",
                 columns, rows, notes=notes, paper_notes=paper_notes,
                 empty="No policy has both in-domain and OOD records.")


def paired_policies(records: pd.DataFrame, policy_a: str, policy_b: str, ref: Reference | None = None) -> Table:
    """Two policies on the same episodes (inner join on episode_id): rates, difference, discordant pairs
    and the exact McNemar p-value, for the OOD episodes, the in-domain episodes and all of them."""
    if policy_a == policy_b:
        raise UsageError("a paired comparison needs two different policies")
    ref = ref or Reference.load()
    df = with_errors(records)
    a = df[df["policy"] == policy_a][["episode_id", "suite", "success"]]
    b = df[df["policy"] == policy_b][["episode_id", "success"]]
    pairs = a.merge(b, on="episode_id", suffixes=("_a", "_b"))
    name_a, name_b = ref.name(policy_a), ref.name(policy_b)
    columns = [Column("rate_a", name_a), Column("rate_b", name_b), Column("diff", f"{name_a} - {name_b}"),
               Column("a_only", f"{name_a} only"), Column("b_only", f"{name_b} only"),
               Column("p", "McNemar p")]
    scopes = [("ood", "OOD", pairs["suite"].isin([s.name for s in ood_suites()])),
              ("in_domain", "in-domain", pairs["suite"].isin([s.name for s in indomain_suites()]))]
    scopes = [s for s in scopes if s[2].any()]
    if len(scopes) > 1:
        scopes.append(("all", "all", pd.Series(True, index=pairs.index)))
    rows = []
    for key, label, mask in scopes:
        sa, sb = pairs.loc[mask, "success_a"], pairs.loc[mask, "success_b"]
        n, a_only, b_only = len(sa), int((sa & ~sb).sum()), int((~sa & sb).sum())
        rows.append(Row(key, label, {
            "rate_a": Cell.rate(int(sa.sum()), n), "rate_b": Cell.rate(int(sb.sum()), n),
            "diff": Cell((sa.sum() - sb.sum()) / n, "diff"),
            "a_only": Cell(float(a_only), "count"), "b_only": Cell(float(b_only), "count"),
            "p": Cell(mcnemar_exact(a_only, b_only), "p"),
        }))
    return Table(
        "pair", f"Paired: {name_a} vs {name_b} on the same episodes",
        f"Episodes both policies ran (joined on episode_id); n = pairs. '{name_a} only' = {name_a} succeeded "
        f"and {name_b} failed. McNemar p = exact two-sided binomial test on the discordant pairs.",
        columns, rows, row_header="episodes",
        empty=f"No episode was run by both {name_a} and {name_b}.",
    )
