"""Tables -> text: markdown, LaTeX, or one long CSV with a row per cell."""

from __future__ import annotations

import io
import math

import pandas as pd

from ..benchmark.errors import UsageError
from .model import Table, indomain_suites, ood_suites
from .paper import Reference, published_tables
from .tables import indomain_table, ood_table, paired_indomain_ood, paired_policies, partial_table, with_errors

FORMATS = ("markdown", "latex", "csv")
TABLE_IDS = ("I", "II", "III")
CSV_COLUMNS = ["table", "row", "label", "column", "value", "k", "n", "ci_lo", "ci_hi", "paper"]


def render_tables(
    records: pd.DataFrame,
    fmt: str = "markdown",
    compare_paper: bool = False,
    tables=("II", "III", "I"),
    grasp_metric: str = "grasped",
    pair: tuple[str, str] | None = None,
) -> str:
    """The tables of ``build_tables`` as one text. ``fmt``: markdown (``"text"`` is an alias), latex, or csv
    (one long CSV, a row per cell)."""
    fmt = check_format(fmt)
    out = build_tables(records, tables, grasp_metric, pair)
    return render(out, fmt, compare_paper, empty="No records.")


def build_tables(
    records: pd.DataFrame,
    tables=("II", "III", "I"),
    grasp_metric: str = "grasped",
    pair: tuple[str, str] | None = None,
    ref: Reference | None = None,
) -> list[Table]:
    """The requested paper tables, in order; then the in-domain vs OOD view when some policy has both
    kinds of records and Table I and an OOD table were asked for; then the paired view of ``pair = (a, b)``.
    Empty when there are no records (and no pair)."""
    tables = check_tables(tables)
    ref = ref or Reference.load(records)
    df = with_errors(records)
    if df.empty and pair is None:
        return []
    builders = {"I": indomain_table, "II": ood_table, "III": lambda r, ref: partial_table(r, ref, grasp_metric)}
    out = [builders[t](df, ref) for t in tables]
    ind = df[df["suite"].isin([s.name for s in indomain_suites()])]
    ood = df[df["suite"].isin([s.name for s in ood_suites()])]
    if set(ind["policy"]) & set(ood["policy"]) and "I" in tables and ({"II", "III"} & set(tables)):
        out.append(paired_indomain_ood(df, ref))
    if pair is not None:
        out.append(paired_policies(df, *pair, ref=ref))
    return out


def render_paper(fmt: str = "markdown", tables=("II", "III", "I")) -> str:
    """The paper's Tables I-III as published (``ood-bench table --paper``); needs no records."""
    return render(published_tables(check_tables(tables)), check_format(fmt), False)


def check_format(fmt: str) -> str:
    fmt = "markdown" if fmt == "text" else fmt
    if fmt not in FORMATS:
        raise UsageError(f"unknown format {fmt!r}; choose from {', '.join(FORMATS)}")
    return fmt


def check_tables(tables) -> tuple[str, ...]:
    tables = tuple(tables)
    unknown = [t for t in tables if t not in TABLE_IDS]
    if unknown:
        raise UsageError(f"unknown table(s) {', '.join(unknown)}; choose from {', '.join(TABLE_IDS)}")
    return tables


def render(tables: list[Table], fmt: str = "markdown", compare_paper: bool = False, empty: str = "") -> str:
    """Tables as one text in ``fmt``; ``empty`` when there is none (markdown and LaTeX)."""
    fmt = check_format(fmt)
    if fmt == "csv":
        frame = pd.concat([_csv_frame(t, compare_paper) for t in tables] or [_csv_frame(None, False)],
                          ignore_index=True)
        buf = io.StringIO()
        frame.to_csv(buf, index=False, lineterminator="\n")
        return buf.getvalue()
    if not tables:
        return empty + "\n"
    write = _markdown if fmt == "markdown" else _latex
    return "\n".join(write(t, compare_paper) for t in tables)


def _cells(table: Table, row, compare_paper: bool) -> list[str]:
    return [row.label] + [row.cells[c.key].text(compare_paper) for c in table.columns]


def _markdown(table: Table, compare_paper: bool) -> str:
    lines = [f"### {table.title}", "", table.caption, ""]
    if not table.rows:
        lines += [table.empty, ""]
    else:
        header = [table.row_header] + [c.label for c in table.columns]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "---|" * len(header))
        for row in table.rows:
            lines.append("| " + " | ".join(s.replace("|", "\\|") for s in _cells(table, row, compare_paper)) + " |")
        lines.append("")
    lines += [f"- {note}" for note in table.shown_notes(compare_paper)]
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
            lines.append(" & ".join(latex_escape(s) for s in _cells(table, row, compare_paper)) + r" \\")
        lines += [r"\hline", r"\end{tabular}"]
    notes = table.shown_notes(compare_paper)
    if notes:
        lines.append(r"\par\smallskip\footnotesize " + r" \par ".join(latex_escape(n) for n in notes))
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


def _csv_frame(table: Table | None, compare_paper: bool) -> pd.DataFrame:
    records = []
    for row in table.rows if table else ():
        for col in table.columns:
            cell = row.cells[col.key]
            records.append({
                "table": table.key, "row": row.key, "label": row.label, "column": col.key,
                "value": cell.value, "k": cell.k, "n": cell.n,
                "ci_lo": None if math.isnan(cell.lo) else cell.lo, "ci_hi": None if math.isnan(cell.hi) else cell.hi,
                "paper": cell.paper if compare_paper or cell.kind == "published" else None,
            })
    frame = pd.DataFrame(records, columns=CSV_COLUMNS)
    return frame.astype({"k": "Int64", "n": "Int64"})
