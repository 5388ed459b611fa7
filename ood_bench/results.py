"""Episode records -> the paper's tables, with 95% Wilson intervals and the paper's published numbers.

Records are what the runner writes, one JSON object per episode, in ``<root>/<run>/records.jsonl``.
``load_records`` reads every run under a results root; ``render_tables`` turns the records into the
paper's Tables II (OOD), III (OOD partial success) and I (in-domain coke can), plus two paired views: one
policy in-domain vs OOD, and two policies on the same episodes (with an exact McNemar test).

Every rate is shown with its 95% Wilson interval and its number of episodes, because 36 episodes a cell
tell little. An episode that ended with an error counts as a failure (for every metric) and is counted in
each table's ``errors`` column. A cell with no episodes prints an em dash, never 0.

The paper's numbers live in ``results/paper/*.csv`` as published (strings, never re-rounded), and the
display names and row order of the policies in ``results/paper/policies.csv``.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from . import paths

PAPER_DIR = paths.RESULTS_DIR / "paper"
Z95 = 1.959963984540054  # two-sided 95% normal quantile
MISSING = "—"
FORMATS = ("markdown", "latex", "csv")
TABLE_IDS = ("I", "II", "III")

OOD_SETTINGS = ("single", "distractor")
ORIENTATIONS = ("horizontal", "vertical", "standing")
# (column key, column label, setting, target) of Table II's per-object columns, in the paper's order
OOD_CELLS = tuple(
    (f"{short_setting}_{short}", f"{label_setting} {short}", setting, target)
    for setting, short_setting, label_setting in (("single", "single", "single"), ("distractor", "distr", "distr."))
    for short, target in (("pear", "pear"), ("mustard", "mustard_bottle"), ("tomato", "tomato_soup_can"))
)
PAPER_EPISODES_PER_OOD_CELL = 36  # DESIGN.md §1: 3x3 positions x 4 robot textures per setting and target

GRASP_METRICS = {
    "grasped": "the target was grasped at any step (`grasped`)",
    "consecutive_grasp": "the target was grasped for at least 5 consecutive steps at some time (`consecutive_grasp`)",
}
REQUIRED_COLUMNS = ("run_id", "policy", "setting", "episode_id", "target", "success", "grasped", "consecutive_grasp")
BOOL_COLUMNS = ("success", "grasped", "consecutive_grasp")
STR_COLUMNS = ("run_id", "policy", "setting", "episode_id", "target", "error")
DEDUP_KEY = ["policy", "episode_id"]

PAPER_FILES = {
    "I": "table_i_indomain.csv",
    "I-variant": "table_i_variant_aggregation.csv",
    "II": "table_ii_ood.csv",
    "III": "table_iii_partial.csv",
}
PAPER_COLUMNS = {
    "I": list(ORIENTATIONS) + ["average"],
    "I-variant": list(ORIENTATIONS) + ["average"],
    "II": [key for key, *_ in OOD_CELLS] + ["single", "distr", "total"],
    "III": ["lift", "grasp"],
}
PAPER_META_COLUMNS = ["paper_label", "policy", "mapping", "note", "source"]


class ResultsError(RuntimeError):
    """Records or reference files that cannot be read or do not have the expected shape."""


# ---------------------------------------------------------------------------------------------- statistics


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for ``k`` successes in ``n`` trials; ``(nan, nan)`` when ``n == 0``."""
    if n < 0 or k < 0 or k > n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    z2 = z * z
    denom = 1 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / denom
    # the ends are exactly 0 and 1 at k = 0 and k = n; say so rather than leave rounding noise
    return (0.0 if k == 0 else centre - half, 1.0 if k == n else centre + half)


def format_rate(k: int, n: int, z: float = Z95) -> str:
    """``'0.278 [0.16, 0.44] n=36'``: rate, 95% Wilson interval, episodes; an em dash when ``n == 0``."""
    return Cell.rate(k, n, z=z).text()


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """Exact two-sided McNemar p-value: the binomial(a_only + b_only, 1/2) test on the discordant pairs."""
    if a_only < 0 or b_only < 0:
        raise ValueError("counts must be non-negative")
    m = a_only + b_only
    if m == 0:
        return 1.0
    tail = sum(math.comb(m, i) for i in range(min(a_only, b_only) + 1))
    return min(1.0, 2 * tail / 2**m)


def difference_interval(p1: float, ci1: tuple[float, float], p2: float, ci2: tuple[float, float]):
    """Newcombe's hybrid score interval for ``p1 - p2`` of two independent proportions, from their
    Wilson intervals (Newcombe 1998, method 10). Returns ``(lo, hi)``."""
    (l1, u1), (l2, u2) = ci1, ci2
    d = p1 - p2
    return (d - math.hypot(p1 - l1, u2 - p2), d + math.hypot(u1 - p1, p2 - l2))


# ---------------------------------------------------------------------------------------------- records


def load_records(root: Path) -> pd.DataFrame:
    """Every episode record under ``root``, one row per (policy, episode_id).

    Reads ``root/<run>/records.jsonl`` for every run directory (``records.parquet`` only where a run has no
    jsonl: the jsonl is the source of truth). A trailing line without its newline that does not parse is a
    record still being written and is ignored; any other unreadable line raises ``ResultsError``.
    Directories without records (e.g. ``results/paper``) are skipped.

    De-duplication: runs are ordered by the modification time of their records file (ties by directory
    name), lines within a run by position, and for each (policy, episode_id) the last record in that order
    is kept: the latest run wins, and within a run the latest line. The kept record may be an errored one.
    """
    root = Path(root)
    if not root.is_dir():
        raise ResultsError(f"results root {root} is not a directory")
    runs = []
    for run_dir in root.iterdir():
        if not run_dir.is_dir():
            continue
        jsonl, parquet = run_dir / "records.jsonl", run_dir / "records.parquet"
        source = jsonl if jsonl.is_file() else parquet if parquet.is_file() else None
        if source is not None:
            runs.append((source.stat().st_mtime_ns, run_dir.name, source))
    frames = []
    for _, name, source in sorted(runs):
        frame = _read_jsonl(source) if source.suffix == ".jsonl" else _read_parquet(source)
        if frame.empty:
            continue
        frame["run_id"] = frame["run_id"].fillna(name) if "run_id" in frame else name
        missing = [c for c in REQUIRED_COLUMNS if c not in frame]
        if missing:
            raise ResultsError(f"{source}: records lack column(s) {', '.join(missing)}")
        frames.append(frame)
    if not frames:
        return pd.DataFrame({c: pd.Series(dtype=bool if c in BOOL_COLUMNS else object) for c in REQUIRED_COLUMNS})
    return clean_records(pd.concat(frames, ignore_index=True))


def clean_records(records: pd.DataFrame) -> pd.DataFrame:
    """Checks the columns, normalises their types (``error`` defaults to ``""``) and de-duplicates on
    (policy, episode_id) keeping the last row. Idempotent; ``render_tables`` applies it to its input."""
    missing = [c for c in REQUIRED_COLUMNS if c not in records]
    if missing:
        raise ResultsError(f"records lack column(s) {', '.join(missing)}")
    df = records.copy()
    if "error" not in df:
        df["error"] = ""
    for col in STR_COLUMNS:
        df[col] = df[col].where(df[col].notna(), "").astype(str)
    df["error"] = df["error"].str.strip()
    for col in BOOL_COLUMNS:
        df[col] = _as_bool(df[col], col)
    return df.drop_duplicates(DEDUP_KEY, keep="last").reset_index(drop=True)


def _read_jsonl(path: Path) -> pd.DataFrame:
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ResultsError(f"cannot read {path}: {e}") from e
    lines = text.split("\n")  # the last item is "" when the file ends with a newline
    rows = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            if i == len(lines) - 1:  # no newline after it: a line still being written
                break
            raise ResultsError(f"{path}:{i + 1}: not valid JSON ({e.msg})") from e
        if not isinstance(row, dict):
            raise ResultsError(f"{path}:{i + 1}: a record must be a JSON object")
        rows.append(row)
    return pd.DataFrame(rows)


def _read_parquet(path: Path) -> pd.DataFrame:
    try:
        return pd.read_parquet(path)
    except Exception as e:  # pyarrow raises several unrelated types for a bad file
        raise ResultsError(f"cannot read {path}: {e}") from e


def _as_bool(series: pd.Series, name: str) -> pd.Series:
    if series.dtype == bool:
        return series

    def convert(value):
        if value is None or (not isinstance(value, str) and pd.isna(value)):
            return False  # e.g. an errored episode that never measured it
        if isinstance(value, (bool, int, float)) and value in (0, 1):
            return bool(value)
        if hasattr(value, "item") and value.item() in (0, 1):  # numpy scalars
            return bool(value.item())
        raise ResultsError(f"column {name!r}: {value!r} is not a boolean")

    return series.map(convert).astype(bool)


# ---------------------------------------------------------------------------------------------- reference data


def load_paper(table: str, paper_dir: Path | None = None) -> pd.DataFrame:
    """A table of the paper's published numbers (``"I"``, ``"I-variant"``, ``"II"``, ``"III"``), all
    values as strings exactly as printed."""
    if table not in PAPER_FILES:
        raise ValueError(f"unknown paper table {table!r}; choose from {', '.join(PAPER_FILES)}")
    path = Path(paper_dir or PAPER_DIR) / PAPER_FILES[table]
    df = _read_csv(path, PAPER_META_COLUMNS + PAPER_COLUMNS[table])
    mapped = df["policy"][df["policy"] != ""]
    if mapped.duplicated().any():
        raise ResultsError(f"{path}: policy {mapped[mapped.duplicated()].iloc[0]!r} is mapped twice")
    return df


def load_policy_names(paper_dir: Path | None = None) -> dict[str, str]:
    """Registry name -> display name, in the row order of the tables (``results/paper/policies.csv``)."""
    path = Path(paper_dir or PAPER_DIR) / "policies.csv"
    df = _read_csv(path, ["policy", "display_name"])
    if df["policy"].duplicated().any():
        raise ResultsError(f"{path}: duplicate policy")
    return dict(zip(df["policy"], df["display_name"]))


def _read_csv(path: Path, columns: list[str]) -> pd.DataFrame:
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (OSError, pd.errors.ParserError) as e:
        raise ResultsError(f"cannot read {path}: {e}") from e
    missing = [c for c in columns if c not in df]
    if missing:
        raise ResultsError(f"{path}: missing column(s) {', '.join(missing)}")
    return df


@dataclass
class Reference:
    """Display names and the paper's tables, read once per rendering."""

    names: dict[str, str]
    paper: dict[str, pd.DataFrame]

    @classmethod
    def load(cls, paper_dir: Path | None = None) -> Reference:
        return cls(load_policy_names(paper_dir), {t: load_paper(t, paper_dir) for t in ("I", "II", "III")})

    def name(self, policy: str) -> str:
        return self.names.get(policy, policy)

    def order(self, policies) -> list[str]:
        rank = {p: i for i, p in enumerate(self.names)}
        return sorted(set(policies), key=lambda p: (rank.get(p, len(rank)), p))

    def paper_row(self, table: str, policy: str) -> dict | None:
        rows = self.paper[table][self.paper[table]["policy"] == policy]
        return rows.iloc[0].to_dict() if len(rows) else None


# ---------------------------------------------------------------------------------------------- table model


@dataclass(frozen=True)
class Cell:
    """One table cell. ``value`` None means no episodes (printed as an em dash)."""

    value: float | None = None
    kind: str = "rate"  # rate | diff | count | p
    n: int | None = None
    k: int | None = None
    lo: float = math.nan
    hi: float = math.nan
    paper: str | None = None  # the paper's number, exactly as published

    @classmethod
    def rate(cls, k: int, n: int, paper: str | None = None, z: float = Z95) -> Cell:
        if n == 0:
            return cls(paper=paper)
        lo, hi = wilson_interval(k, n, z)
        return cls(k / n, "rate", n, k, lo, hi, paper)

    def text(self, compare_paper: bool = False) -> str:
        if self.value is None:
            out = MISSING
        elif self.kind == "count":
            out = str(int(self.value))
        elif self.kind == "p":
            out = f"{self.value:.3f}" if self.value >= 0.001 else "<0.001"
        else:
            sign = "+" if self.kind == "diff" else ""
            out = f"{self.value:{sign}.3f}"
            if not (math.isnan(self.lo) or math.isnan(self.hi)):
                out += f" [{self.lo:{sign}.2f}, {self.hi:{sign}.2f}]"
            if self.n is not None:
                out += f" n={self.n}"
        if compare_paper and self.paper:
            out += f" (paper {self.paper})"
        return out


@dataclass(frozen=True)
class Column:
    key: str
    label: str


@dataclass
class Row:
    key: str  # policy registry name (or the scope of a paired comparison)
    label: str
    cells: dict[str, Cell]


@dataclass
class Table:
    key: str
    title: str
    caption: str
    columns: list[Column]
    rows: list[Row]
    row_header: str = "policy"
    notes: list[str] = field(default_factory=list)  # always shown
    paper_notes: list[str] = field(default_factory=list)  # shown with compare_paper
    empty: str = "No records for this table."


def _rate(frame: pd.DataFrame, metric: str = "success", paper: str | None = None) -> Cell:
    # errored episodes were set to failures by _with_errors
    return Cell.rate(int(frame[metric].sum()), len(frame), paper)


def _errors(frame: pd.DataFrame) -> Cell:
    return Cell(float(frame["errored"].sum()), "count")


def _with_errors(records: pd.DataFrame) -> pd.DataFrame:
    df = clean_records(records)
    df["errored"] = df["error"] != ""
    for col in BOOL_COLUMNS:
        df[col] = df[col] & ~df["errored"]
    return df


def _average(frame: pd.DataFrame, paper: str | None = None) -> Cell:
    """SIMPLER's in-domain average: the mean of the three orientation rates (— unless all three ran).
    When the orientations have equal n the mean is the pooled rate, and the interval is its Wilson interval;
    otherwise no interval is given."""
    parts = [frame[frame["setting"] == o] for o in ORIENTATIONS]
    if any(len(p) == 0 for p in parts):
        return Cell(paper=paper)
    mean = sum(p["success"].mean() for p in parts) / len(parts)
    k, n = int(sum(p["success"].sum() for p in parts)), sum(len(p) for p in parts)
    if len({len(p) for p in parts}) == 1:
        lo, hi = wilson_interval(k, n)
        return Cell(mean, "rate", n, k, lo, hi, paper)
    return Cell(mean, "rate", n, None, paper=paper)


def _paper_notes(ref: Reference, table: str, policies: list[str]) -> list[str]:
    paper = ref.paper[table]
    notes = [f"(paper x): {src}, as published." for src in dict.fromkeys(paper["source"])]
    unmapped = [ref.name(p) for p in policies if ref.paper_row(table, p) is None]
    if unmapped:
        notes.append(f"No published row for {', '.join(unmapped)}.")
    for p in policies:
        row = ref.paper_row(table, p)
        if row and row["note"]:
            notes.append(f"{ref.name(p)} vs paper row '{row['paper_label']}': {row['note']}.")
    return notes


def _off_grid(ref: Reference, policies: list[str]) -> str | None:
    """Published Table II per-object values (36 episodes each) that are not a multiple of 1/36."""
    n = PAPER_EPISODES_PER_OOD_CELL
    grid = {f"{k / n:.3f}" for k in range(n + 1)}
    found = []
    for p in policies:
        row = ref.paper_row("II", p)
        if row is None:
            continue
        found += [f"{row['paper_label']} {label} {row[key]}" for key, label, *_ in OOD_CELLS
                  if f"{float(row[key]):.3f}" not in grid]
    if not found:
        return None
    return (f"Published values that are not a multiple of 1/{n} although each cell has {n} episodes, "
            f"shown as published: {'; '.join(found)}.")


def _error_note(df: pd.DataFrame) -> list[str]:
    count = int(df["errored"].sum())
    return [f"{count} episode(s) ended with an error; they count as failures (errors column)."] if count else []


# ---------------------------------------------------------------------------------------------- tables


def ood_table(records: pd.DataFrame, ref: Reference | None = None) -> Table:
    """Table II: OOD success rate per object and setting, pooled per setting and in total."""
    ref = ref or Reference.load()
    df = _with_errors(records)
    ood = df[df["setting"].isin(OOD_SETTINGS)]
    columns = [Column(key, label) for key, label, *_ in OOD_CELLS]
    columns += [Column("single", "single"), Column("distr", "distr."), Column("total", "total"),
                Column("errors", "errors")]
    policies = ref.order(ood["policy"])
    rows = []
    for policy in policies:
        g = ood[ood["policy"] == policy]
        paper = ref.paper_row("II", policy) or {}
        cells = {key: _rate(g[(g["setting"] == setting) & (g["target"] == target)], paper=paper.get(key))
                 for key, _, setting, target in OOD_CELLS}
        cells["single"] = _rate(g[g["setting"] == "single"], paper=paper.get("single"))
        cells["distr"] = _rate(g[g["setting"] == "distractor"], paper=paper.get("distr"))
        cells["total"] = _rate(g, paper=paper.get("total"))
        cells["errors"] = _errors(g)
        rows.append(Row(policy, ref.name(policy), cells))
    off_grid = _off_grid(ref, policies)
    return Table(
        "II", "Table II. OOD success rate (success = lift)",
        "Rate [95% Wilson interval] n=episodes. single / distr. pool the episodes of that setting, total pools "
        "all OOD episodes. Errored episodes count as failures.",
        columns, rows, notes=_error_note(ood),
        paper_notes=_paper_notes(ref, "II", policies) + ([off_grid] if off_grid else []),
    )


def partial_table(records: pd.DataFrame, ref: Reference | None = None, grasp_metric: str = "grasped") -> Table:
    """Table III: OOD partial success, lift (= success) and grasp, pooled over all OOD episodes."""
    if grasp_metric not in GRASP_METRICS:
        raise ValueError(f"grasp_metric must be one of {', '.join(GRASP_METRICS)}, got {grasp_metric!r}")
    ref = ref or Reference.load()
    df = _with_errors(records)
    ood = df[df["setting"].isin(OOD_SETTINGS)]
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
        columns, rows, notes=_error_note(ood), paper_notes=_paper_notes(ref, "III", policies),
    )


def indomain_table(records: pd.DataFrame, ref: Reference | None = None) -> Table:
    """Table I: in-domain coke can per orientation, and SIMPLER's average over the three orientations."""
    ref = ref or Reference.load()
    df = _with_errors(records)
    ind = df[df["setting"].isin(ORIENTATIONS)]
    columns = [Column(o, o) for o in ORIENTATIONS] + [Column("average", "average"), Column("errors", "errors")]
    policies = ref.order(ind["policy"])
    rows = []
    for policy in policies:
        g = ind[ind["policy"] == policy]
        paper = ref.paper_row("I", policy) or {}
        cells = {o: _rate(g[g["setting"] == o], paper=paper.get(o)) for o in ORIENTATIONS}
        cells["average"] = _average(g, paper.get("average"))
        cells["errors"] = _errors(g)
        rows.append(Row(policy, ref.name(policy), cells))
    return Table(
        "I", "Table I. In-domain pick coke can (visual matching)",
        "Rate [95% Wilson interval] n=episodes. average = mean of the three orientation rates, as SIMPLER's "
        "metrics script computes it (— unless all three were run); its interval is the Wilson interval of "
        "the pooled episodes, given only when the orientations have equal n (the mean then equals the pooled "
        "rate). Errored episodes count as failures.",
        columns, rows, notes=_error_note(ind), paper_notes=_paper_notes(ref, "I", policies),
    )


def paired_indomain_ood(records: pd.DataFrame, ref: Reference | None = None) -> Table:
    """Each policy with both kinds of records: in-domain (Table I average) vs OOD (Table II total)."""
    ref = ref or Reference.load()
    df = _with_errors(records)
    ind, ood = df[df["setting"].isin(ORIENTATIONS)], df[df["setting"].isin(OOD_SETTINGS)]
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
                 "in-domain = Table I average over the three orientations; OOD = Table II total.",
                 columns, rows, notes=notes, paper_notes=paper_notes,
                 empty="No policy has both in-domain and OOD records.")


def paired_policies(records: pd.DataFrame, policy_a: str, policy_b: str, ref: Reference | None = None) -> Table:
    """Two policies on the same episodes (inner join on episode_id): rates, difference, discordant pairs
    and the exact McNemar p-value, for the OOD episodes, the in-domain episodes and all of them."""
    if policy_a == policy_b:
        raise ValueError("a paired comparison needs two different policies")
    ref = ref or Reference.load()
    df = _with_errors(records)
    a = df[df["policy"] == policy_a][["episode_id", "setting", "success"]]
    b = df[df["policy"] == policy_b][["episode_id", "success"]]
    pairs = a.merge(b, on="episode_id", suffixes=("_a", "_b"))
    name_a, name_b = ref.name(policy_a), ref.name(policy_b)
    columns = [Column("rate_a", name_a), Column("rate_b", name_b), Column("diff", f"{name_a} - {name_b}"),
               Column("a_only", f"{name_a} only"), Column("b_only", f"{name_b} only"),
               Column("p", "McNemar p")]
    scopes = [("ood", "OOD", pairs["setting"].isin(OOD_SETTINGS)),
              ("in_domain", "in-domain", pairs["setting"].isin(ORIENTATIONS))]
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


# ---------------------------------------------------------------------------------------------- rendering


def render_tables(
    records: pd.DataFrame,
    fmt: str = "markdown",
    compare_paper: bool = False,
    tables=("II", "III", "I"),
    grasp_metric: str = "grasped",
    pair: tuple[str, str] | None = None,
    *,
    paper_dir: Path | None = None,
) -> str:
    """The requested paper tables, in order; then the in-domain vs OOD view when some policy has both
    kinds of records and Table I and an OOD table were asked for; then the paired view of ``pair = (a, b)``.
    ``fmt``: markdown (``"text"`` is an alias), latex, or csv (one long CSV, a row per cell)."""
    fmt = _check_format(fmt)
    unknown = [t for t in tables if t not in TABLE_IDS]
    if unknown:
        raise ValueError(f"unknown table(s) {', '.join(unknown)}; choose from {', '.join(TABLE_IDS)}")
    ref = Reference.load(paper_dir)
    df = _with_errors(records)
    if df.empty and pair is None:
        return _render([], fmt, compare_paper, empty="No records.")
    builders = {"I": indomain_table, "II": ood_table, "III": lambda r, ref: partial_table(r, ref, grasp_metric)}
    out = [builders[t](df, ref) for t in tables]
    ind, ood = df[df["setting"].isin(ORIENTATIONS)], df[df["setting"].isin(OOD_SETTINGS)]
    both = set(ind["policy"]) & set(ood["policy"])
    if both and "I" in tables and ({"II", "III"} & set(tables)):
        out.append(paired_indomain_ood(df, ref))
    if pair is not None:
        out.append(paired_policies(df, *pair, ref=ref))
    return _render(out, fmt, compare_paper)


def render_paired_indomain_ood(records: pd.DataFrame, fmt: str = "markdown", compare_paper: bool = False,
                               *, paper_dir: Path | None = None) -> str:
    return _render([paired_indomain_ood(records, Reference.load(paper_dir))], _check_format(fmt), compare_paper)


def render_paired_policies(records: pd.DataFrame, policy_a: str, policy_b: str, fmt: str = "markdown",
                           *, paper_dir: Path | None = None) -> str:
    return _render([paired_policies(records, policy_a, policy_b, Reference.load(paper_dir))],
                   _check_format(fmt), False)


def render_table(table: Table, fmt: str = "markdown", compare_paper: bool = False) -> str:
    return _render([table], _check_format(fmt), compare_paper)


def _check_format(fmt: str) -> str:
    fmt = "markdown" if fmt == "text" else fmt
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; choose from {', '.join(FORMATS)}")
    return fmt


def _render(tables: list[Table], fmt: str, compare_paper: bool, empty: str = "") -> str:
    if fmt == "csv":
        frame = pd.concat([_csv_frame(t, compare_paper) for t in tables] or [_csv_frame(None, False)],
                          ignore_index=True)
        buf = io.StringIO()
        frame.to_csv(buf, index=False, lineterminator="\n")
        return buf.getvalue()
    if not tables:
        return empty + "\n"
    render = _markdown if fmt == "markdown" else _latex
    return "\n".join(render(t, compare_paper) for t in tables)


def _notes(table: Table, compare_paper: bool) -> list[str]:
    return table.notes + (table.paper_notes if compare_paper and table.rows else [])


def _markdown(table: Table, compare_paper: bool) -> str:
    lines = [f"### {table.title}", "", table.caption, ""]
    if not table.rows:
        lines += [table.empty, ""]
    else:
        header = [table.row_header] + [c.label for c in table.columns]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "---|" * len(header))
        for row in table.rows:
            cells = [row.label] + [row.cells[c.key].text(compare_paper) for c in table.columns]
            lines.append("| " + " | ".join(s.replace("|", "\\|") for s in cells) + " |")
        lines.append("")
    lines += [f"- {note}" for note in _notes(table, compare_paper)]
    return "\n".join(lines).rstrip("\n") + "\n"


_LATEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                  "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
                  "—": "---", "<": r"\textless{}", ">": r"\textgreater{}"}


def latex_escape(text: str) -> str:
    """Escapes LaTeX's special characters; `backticked` spans become \\texttt{}."""
    parts = text.split("`")
    out = []
    for i, part in enumerate(parts):
        escaped = "".join(_LATEX_SPECIAL.get(ch, ch) for ch in part)
        out.append(rf"\texttt{{{escaped}}}" if i % 2 else escaped)
    return "".join(out)


def _latex(table: Table, compare_paper: bool) -> str:
    caption = latex_escape(f"{table.title}. {table.caption}")
    lines = [r"\begin{table}[ht]", r"\centering", rf"\caption{{{caption}}}"]
    if not table.rows:
        lines.append(latex_escape(table.empty))
    else:
        lines += [r"\begin{tabular}{" + "l" * (len(table.columns) + 1) + "}", r"\hline",
                  " & ".join(latex_escape(s) for s in [table.row_header] + [c.label for c in table.columns])
                  + r" \\", r"\hline"]
        for row in table.rows:
            cells = [row.label] + [row.cells[c.key].text(compare_paper) for c in table.columns]
            lines.append(" & ".join(latex_escape(s) for s in cells) + r" \\")
        lines += [r"\hline", r"\end{tabular}"]
    notes = _notes(table, compare_paper)
    if notes:
        lines.append(r"\par\smallskip\footnotesize " + r" \par ".join(latex_escape(n) for n in notes))
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


CSV_COLUMNS = ["table", "row", "label", "column", "value", "k", "n", "ci_lo", "ci_hi", "paper"]


def _csv_frame(table: Table | None, compare_paper: bool) -> pd.DataFrame:
    records = []
    for row in table.rows if table else ():
        for col in table.columns:
            cell = row.cells[col.key]
            records.append({
                "table": table.key, "row": row.key, "label": row.label, "column": col.key,
                "value": cell.value, "k": cell.k, "n": cell.n,
                "ci_lo": None if math.isnan(cell.lo) else cell.lo, "ci_hi": None if math.isnan(cell.hi) else cell.hi,
                "paper": cell.paper if compare_paper else None,
            })
    frame = pd.DataFrame(records, columns=CSV_COLUMNS)
    return frame.astype({"k": "Int64", "n": "Int64"})
