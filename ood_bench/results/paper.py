"""The paper's published numbers (``results/paper/*.csv``) and the policies' display names.

The CSVs keep the numbers as printed (strings, never re-rounded). Each row names the ood-bench policy it is
compared with (``policy``, a registry name); display names come from the policy's YAML
(``policies/<name>.yaml``, ``display_name``), and only for a policy with no YAML here (one served from another
checkout through ``remote://``) from its records. Table rows follow the order of the paper's rows, then the
other policies by name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import pandas as pd

from ..benchmark import paths
from ..benchmark.errors import DataError
from ..benchmark.records import recorded_display_names
from ..policies.registry import display_name
from .model import PARTIAL_COLUMNS, Cell, Column, Row, Table, indomain_columns, ood_columns

PAPER_FILES = {
    "I": "table_i_indomain.csv",
    "I-variant": "table_i_variant_aggregation.csv",
    "II": "table_ii_ood.csv",
    "III": "table_iii_partial.csv",
}
META_COLUMNS = ["paper_label", "policy", "mapping", "note", "source"]
CITATION = "Dey et al. 2024, arXiv 2409.15250"


def load_paper(table: str) -> pd.DataFrame:
    """A table of the paper's published numbers (``"I"``, ``"I-variant"``, ``"II"``, ``"III"``), all
    values as strings exactly as printed."""
    if table not in PAPER_FILES:
        raise DataError(f"unknown paper table {table!r}; choose from {', '.join(PAPER_FILES)}")
    return _load_paper(table).copy()


@lru_cache(maxsize=None)
def _load_paper(table: str) -> pd.DataFrame:
    path = paths.data_file("results", "paper", PAPER_FILES[table])
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (OSError, pd.errors.ParserError) as e:
        raise DataError(f"cannot read {path}: {e}") from e
    missing = [c for c in META_COLUMNS if c not in df]
    if missing:
        raise DataError(f"{path}: missing column(s) {', '.join(missing)}")
    mapped = df["policy"][df["policy"] != ""]
    if mapped.duplicated().any():
        raise DataError(f"{path}: policy {mapped[mapped.duplicated()].iloc[0]!r} is mapped twice")
    return df


def value_columns(table: str) -> list[str]:
    """The published value columns of a paper table, in the file's order."""
    return [c for c in _load_paper(table).columns if c not in META_COLUMNS]


@dataclass
class Reference:
    """The paper's tables and the policies' display names, as the table builders use them."""

    paper: dict[str, pd.DataFrame]
    recorded_names: dict[str, str] = field(default_factory=dict)  # policy -> display name in its records

    @classmethod
    def load(cls, records: pd.DataFrame | None = None) -> Reference:
        return cls({t: load_paper(t) for t in ("I", "II", "III")}, recorded_display_names(records))

    def name(self, policy: str) -> str:
        return display_name(policy, default=self.recorded_names.get(policy))

    def order(self, policies) -> list[str]:
        """The paper's row order (Table II, then I, then III), then every other policy by name."""
        ranked = [p for t in ("II", "I", "III") for p in self.paper[t]["policy"] if p]
        rank = {p: i for i, p in reversed(list(enumerate(ranked)))}
        return sorted(set(policies), key=lambda p: (rank.get(p, len(rank)), p))

    def paper_row(self, table: str, policy: str) -> dict | None:
        rows = self.paper[table][self.paper[table]["policy"] == policy]
        return rows.iloc[0].to_dict() if len(rows) else None

    def notes(self, table: str, policies: list[str]) -> list[str]:
        """Footnotes of a table compared with the paper: sources, unmapped policies, per-row notes."""
        notes = [f"(paper x): {src}, as published." for src in dict.fromkeys(self.paper[table]["source"])]
        unmapped = [self.name(p) for p in policies if self.paper_row(table, p) is None]
        if unmapped:
            notes.append(f"No published row for {', '.join(unmapped)}.")
        for p in policies:
            row = self.paper_row(table, p)
            if row and row["note"]:
                notes.append(f"{self.name(p)} vs paper row '{row['paper_label']}': {row['note']}.")
        return notes


PUBLISHED_TITLES = {
    "II": "Table II (published). OOD success rate (success = lift)",
    "III": "Table III (published). OOD partial success",
    "I": "Table I (published). In-domain pick coke can (visual matching)",
    "I-variant": "Table I (published). In-domain pick coke can (variant aggregation)",
}


def published_tables(tables=("II", "III", "I")) -> list[Table]:
    """The paper's tables as published, one row per paper row (``ood-bench table --paper``)."""
    layout = {"II": ood_columns(), "III": PARTIAL_COLUMNS, "I": indomain_columns(), "I-variant": indomain_columns()}
    out = []
    for table in tables:
        df = load_paper(table)
        labels = {c.key: c.label for c in layout[table]}
        columns = [Column(key, labels.get(key, key)) for key in value_columns(table)]
        columns.append(Column("policy", "ood-bench policy"))
        rows = []
        for _, r in df.iterrows():
            cells = {c: Cell.published(r[c]) for c in value_columns(table)}
            cells["policy"] = Cell(kind="published", paper=r["policy"] or None)
            rows.append(Row(r["paper_label"], r["paper_label"], cells))
        notes = [f"{r['paper_label']}: {r['note']}." for _, r in df.iterrows() if r["note"]]
        notes.append(f"{', '.join(dict.fromkeys(df['source']))}; values exactly as printed.")
        out.append(Table(f"paper-{table}", PUBLISHED_TITLES[table],
                         "The paper's numbers as published, with the ood-bench policy each row is compared with.",
                         columns, rows, row_header="paper row", notes=notes))
    return out
