"""The table model (cells, columns, rows, tables) and the layout of the paper's tables.

The layout is derived from ``scenes/suites.yaml``: Table II has one column per (suite, target) of the
suites marked ``table: II`` (key ``<suite>/<target>``, e.g. ``single/pear``), then one pooled column per
setting and the total; Table I one column per suite marked ``table: I`` and their average. A target added
to the YAML is a new column with no code change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..benchmark import suites
from .stats import Z95, wilson_interval

MISSING = "—"


@dataclass(frozen=True)
class Cell:
    """One table cell. ``value`` None means no episodes (printed as an em dash)."""

    value: float | None = None
    kind: str = "rate"  # rate | diff | count | p | published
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

    @classmethod
    def published(cls, text: str) -> Cell:
        """A number of the paper on its own (``table --paper``), printed exactly as published."""
        return cls(float(text) if text else None, "published", paper=text or None)

    def parts(self) -> dict[str, str]:
        """The printed pieces of the cell: ``value`` ('0.278', '+0.120', '12', '<0.001', '—'), ``interval``
        ('[0.16, 0.44]', or '' when there is none), ``n`` ('n=36' or '') and ``paper`` (as published, or '')."""
        out = {"value": MISSING, "interval": "", "n": "", "paper": self.paper or ""}
        if self.kind == "published":
            out["value"] = self.paper or MISSING
        elif self.value is None:
            return out
        elif self.kind == "count":
            out["value"] = str(int(self.value))
        elif self.kind == "p":
            out["value"] = f"{self.value:.3f}" if self.value >= 0.001 else "<0.001"
        else:
            sign = "+" if self.kind == "diff" else ""
            out["value"] = f"{self.value:{sign}.3f}"
            if not (math.isnan(self.lo) or math.isnan(self.hi)):
                out["interval"] = f"[{self.lo:{sign}.2f}, {self.hi:{sign}.2f}]"
            if self.n is not None:
                out["n"] = f"n={self.n}"
        return out

    def text(self, compare_paper: bool = False) -> str:
        parts = self.parts()
        if self.kind == "published":
            return parts["value"]
        out = " ".join(parts[k] for k in ("value", "interval", "n") if parts[k])
        if compare_paper and self.paper:
            out += f" (paper {self.paper})"
        return out


def format_rate(k: int, n: int, z: float = Z95) -> str:
    """``'0.278 [0.16, 0.44] n=36'``: rate, 95% Wilson interval, episodes; an em dash when ``n == 0``."""
    return Cell.rate(k, n, z=z).text()


@dataclass(frozen=True)
class Column:
    key: str
    label: str


@dataclass
class Row:
    key: str  # policy registry name (or the scope of a paired comparison, or the paper's row label)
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

    def shown_notes(self, compare_paper: bool = False) -> list[str]:
        """The notes printed under the table: its own, and the paper's when compared with it."""
        return self.notes + (self.paper_notes if compare_paper and self.rows else [])


# ---------------------------------------------------------------------------------------------- layout


@dataclass(frozen=True)
class OodCell:
    """A per-object column of Table II."""

    key: str  # <suite>/<target>
    label: str
    suite: str
    target: str


def ood_suites() -> list[suites.Suite]:
    return suites.definitions("II")


def indomain_suites() -> list[suites.Suite]:
    return suites.definitions("I")


def ood_cells() -> list[OodCell]:
    return [OodCell(f"{s.name}/{t}", f"{s.label} {suites.target_label(t)}", s.name, t)
            for s in ood_suites() for t in s.targets]


def ood_columns() -> list[Column]:
    """Table II's value columns: per (suite, target), per setting, total."""
    return ([Column(c.key, c.label) for c in ood_cells()] + [Column(s.name, s.label) for s in ood_suites()]
            + [Column("total", "total")])


def indomain_columns() -> list[Column]:
    """Table I's value columns: per orientation, and their average."""
    return [Column(s.name, s.label) for s in indomain_suites()] + [Column("average", "average")]


PARTIAL_COLUMNS = [Column("lift", "lift"), Column("grasp", "grasp")]  # Table III
