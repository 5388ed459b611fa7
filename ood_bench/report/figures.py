"""The report's figures: bar charts of the tables' cells, with their 95% Wilson intervals.

Every figure is drawn from the cells of a ``results`` table (the numbers are never recomputed here): a
group of bars per table column, one bar per policy in the policy's colour (the same colour in every figure
and on the page), its interval as an error bar, its k/n above it, and with ``compare_paper`` the paper's
published value as a hatched bar beside it. Figures are written as PNG and SVG.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..benchmark import suites
from ..results import Cell, Table
from ..results.model import ood_cells, ood_suites

PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
           "#17becf"]  # matplotlib's tab10
NO_EPISODES = "no episodes"


def policy_colours(policies: list[str]) -> dict[str, str]:
    """One colour per policy, by its place in the report's policy order (the tables' order)."""
    return {p: PALETTE[i % len(PALETTE)] for i, p in enumerate(policies)}


@dataclass(frozen=True)
class Group:
    """One group of bars: a table column, each policy's cell in it."""

    label: str
    cells: dict[str, Cell]
    block: str = ""  # neighbouring groups of another block are set apart by a dashed line
    missing: str = NO_EPISODES  # written where a policy's cell has no value


@dataclass(frozen=True)
class Chart:
    stem: str  # file name without extension
    title: str
    ylabel: str
    groups: list[Group]
    caption: str


@dataclass(frozen=True)
class FigureFiles:
    stem: str
    title: str
    caption: str
    png: Path
    svg: Path


def _column(table: Table, key: str) -> dict[str, Cell]:
    return {row.key: row.cells[key] for row in table.rows}


def ood_chart(table: Table) -> Chart:
    """Table II as a figure: each (suite, target), each setting pooled, all OOD episodes."""
    groups = [Group(f"{suites.target_label(c.target)}\n{_suite_label(c.suite)}", _column(table, c.key), c.suite)
              for c in ood_cells()]
    groups += [Group(f"pooled\n{s.label}", _column(table, s.name), "pooled") for s in ood_suites()]
    groups.append(Group("total\nOOD", _column(table, "total"), "pooled"))
    return Chart("ood_success", "OOD success rate per target and setting (Table II)", "success rate (lift)", groups,
                 "Success (= lift) per target in each setting, each setting pooled, and all OOD episodes. "
                 + _bars_caption())


def partial_chart(table: Table) -> Chart:
    """Table III as a figure: lift and grasp, pooled over the OOD episodes."""
    grasp = next(c for c in table.columns if c.key.startswith("grasp_"))
    groups = [Group("lift\n(= success)", _column(table, "lift")),
              Group(f"grasp\n({grasp.key.removeprefix('grasp_')})", _column(table, grasp.key))]
    return Chart("ood_lift_vs_grasp", "OOD lift vs grasp (Table III)", "rate over OOD episodes", groups,
                 f"{table.caption} " + _bars_caption())


def indomain_ood_chart(indomain: Table, ood: Table) -> Chart:
    """Each policy in domain (Table I average) and out of domain (Table II total)."""
    groups = [Group("in-domain\n(Table I average)", _column(indomain, "average"), missing="not every orientation run"),
              Group("OOD\n(Table II total)", _column(ood, "total"))]
    return Chart("indomain_vs_ood", "In-domain vs OOD success rate", "success rate (lift)", groups,
                 "In-domain = mean of the coke-can orientations (interval only when they have equal n); "
                 "OOD = all OOD episodes. " + _bars_caption())


def _suite_label(name: str) -> str:
    return next(s.label for s in ood_suites() if s.name == name)


def _bars_caption() -> str:
    return ("Bars: rate per policy; error bars: 95% Wilson interval; above each bar: successes/episodes.")


def draw(chart: Chart, policies: list[str], names: dict[str, str], colours: dict[str, str],
         compare_paper: bool = False):
    """The chart as a matplotlib ``Figure`` (no pyplot state)."""
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    n_groups, n_policies = len(chart.groups), max(len(policies), 1)
    compare_paper = compare_paper and any(g.cells.get(p, Cell()).paper for g in chart.groups for p in policies)
    slot = min(0.8 / n_policies, 0.4)  # one policy's share of a group's width
    per_group = 0.3 * n_policies * (1.6 if compare_paper else 1) + 0.5
    legend = 0.09 * max(len(names.get(p, p)) for p in policies) + 0.6 if policies else 0
    width = min(14.0, max(5.5, 1.2 + legend + n_groups * per_group))
    fig = Figure(figsize=(width, 4.2), layout="constrained")
    ax = fig.add_subplot()
    annotate = n_policies <= 4
    for g, group in enumerate(chart.groups):
        empty = all(group.cells.get(p, Cell()).value is None for p in policies)
        if empty:  # one label for the whole group
            ax.text(g, 0.02, group.missing, rotation=90, ha="center", va="bottom", fontsize=7, color="0.55")
        for p, policy in enumerate(policies):
            centre = g + slot * (p + 0.5 - n_policies / 2)
            cell = group.cells.get(policy, Cell())
            ours_x, bar = (centre - slot * 0.22, slot * 0.5) if compare_paper else (centre, slot * 0.85)
            if not empty:
                _bar(ax, ours_x, bar, cell, colours[policy], annotate, group.missing)
            if compare_paper and cell.paper:
                ax.bar(centre + slot * 0.27, float(cell.paper), slot * 0.4, color=colours[policy], alpha=0.35,
                       hatch="///", edgecolor=colours[policy], linewidth=0.8)
    for g in range(1, n_groups):
        if chart.groups[g].block != chart.groups[g - 1].block:
            ax.axvline(g - 0.5, color="0.75", linestyle="--", linewidth=0.8)
    ax.set_xticks(range(n_groups), [group.label for group in chart.groups], fontsize=9)
    ax.set_xlim(-0.6, n_groups - 0.4)
    ax.set_ylim(0, 1.12)
    ax.set_yticks([0, 0.2, 0.4, 0.6, 0.8, 1.0])
    ax.set_ylabel(chart.ylabel)
    ax.set_title(chart.title, fontsize=11, loc="left")
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)
    ax.spines[["top", "right"]].set_visible(False)
    handles = [Patch(color=colours[p], label=names.get(p, p)) for p in policies]
    handles.append(Line2D([], [], color="0.25", marker="_", markersize=9, linestyle="-", linewidth=1.2,
                          label="95% Wilson interval"))
    if compare_paper:
        handles.append(Patch(facecolor="white", edgecolor="0.4", hatch="///", label="paper (as published)"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=9)
    return fig


def _bar(ax, x: float, width: float, cell: Cell, colour: str, annotate: bool, missing: str):
    if cell.value is None:
        ax.text(x, 0.02, missing, rotation=90, ha="center", va="bottom", fontsize=7, color="0.55")
        return
    ax.bar(x, cell.value, width, color=colour)
    top = cell.value
    if not (math.isnan(cell.lo) or math.isnan(cell.hi)):
        ax.errorbar(x, cell.value, yerr=[[cell.value - cell.lo], [cell.hi - cell.value]], fmt="none",
                    ecolor=_darker(colour), elinewidth=1.2, capsize=3)  # the policy's, also seen on a zero bar
        top = cell.hi
    if annotate and cell.n is not None:
        label = f"{cell.k}/{cell.n}" if cell.k is not None else f"n={cell.n}, no interval"
        ax.text(x, top + 0.015, label, ha="center", va="bottom", fontsize=7)


def _darker(colour: str, factor: float = 0.55) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb

    return tuple(c * factor for c in to_rgb(colour))


def save(fig, folder: Path, stem: str) -> tuple[Path, Path]:
    """Write the figure as ``<stem>.png`` (150 dpi) and ``<stem>.svg``; returns both paths."""
    folder.mkdir(parents=True, exist_ok=True)
    png, svg = folder / f"{stem}.png", folder / f"{stem}.svg"
    fig.savefig(png, dpi=150, metadata={"Software": None})
    fig.savefig(svg, metadata={"Date": None})
    return png, svg


def write_figures(charts: list[Chart], folder: Path, policies: list[str], names: dict[str, str],
                  colours: dict[str, str], compare_paper: bool = False) -> list[FigureFiles]:
    out = []
    for chart in charts:
        png, svg = save(draw(chart, policies, names, colours, compare_paper), folder, chart.stem)
        out.append(FigureFiles(chart.stem, chart.title, chart.caption, png, svg))
    return out
