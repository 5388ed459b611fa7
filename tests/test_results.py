"""Records -> tables: statistics, loading, table cells, formats and the paper's reference numbers."""

from __future__ import annotations

import io
import math
import re

import pandas as pd
import pytest
from recordkit import ORIENTATIONS, rec

from ood_bench import results as R
from ood_bench.benchmark.errors import UsageError

Z = 1.959963984540054


@pytest.fixture
def records():
    """openvla: OOD only, with an errored episode; revla-ds-gradual: in-domain, balanced; rt-1-x: in-domain,
    unbalanced; octo-base: in-domain, one orientation missing."""
    rows = [
        rec("openvla", "single/pear/000", True),
        rec("openvla", "single/pear/001", True, consecutive=False),
        rec("openvla", "single/pear/002", False, grasped=True, consecutive=True),
        rec("openvla", "single/mustard_bottle/000", False),
        rec("openvla", "distractor/pear/000", True, error="RuntimeError: physx"),  # counts as a failure
        rec("openvla", "distractor/pear/001", False, grasped=True),
        rec("revla-ds-gradual", "horizontal/000", True),
        rec("revla-ds-gradual", "horizontal/001", False),
        rec("revla-ds-gradual", "vertical/000", True),
        rec("revla-ds-gradual", "vertical/001", True),
        rec("revla-ds-gradual", "standing/000", False),
        rec("revla-ds-gradual", "standing/001", False),
        rec("rt-1-x", "horizontal/000", True),
        rec("rt-1-x", "vertical/000", False),
        rec("rt-1-x", "vertical/001", False),
        rec("rt-1-x", "standing/000", True),
        rec("octo-base", "horizontal/000", True),
        rec("octo-base", "vertical/000", False),
    ]
    return pd.DataFrame(rows)


def cells(table):
    return {row.key: {key: cell.text() for key, cell in row.cells.items()} for row in table.rows}


def md_rows(text, title):
    """Data rows of the markdown table under ``### <title>...`` as lists of cell strings."""
    block = text.split(f"### {title}")[1].split("\n### ")[0]
    lines = [line for line in block.splitlines() if line.startswith("| ")]
    return [[c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]] for line in lines[1:]]


# ---------------------------------------------------------------------------------------------- statistics


def closed_form(k, n, z=Z):
    """The Wilson interval written as (k + z^2/2 +- z sqrt(k(n-k)/n + z^2/4)) / (n + z^2)."""
    root = z * math.sqrt(k * (n - k) / n + z * z / 4)
    return ((k + z * z / 2 - root) / (n + z * z), (k + z * z / 2 + root) / (n + z * z))


def test_wilson_zero_successes():
    lo, hi = R.wilson_interval(0, 36)
    assert lo == 0.0
    assert hi == pytest.approx(Z**2 / (36 + Z**2), abs=1e-12)
    assert hi == pytest.approx(0.09642, abs=1e-5)


def test_wilson_ten_of_36_matches_closed_form():
    lo, hi = R.wilson_interval(10, 36)
    elo, ehi = closed_form(10, 36)
    assert (lo, hi) == (pytest.approx(elo, abs=1e-12), pytest.approx(ehi, abs=1e-12))
    assert (lo, hi) == (pytest.approx(0.15848, abs=1e-5), pytest.approx(0.43992, abs=1e-5))


def test_wilson_all_successes():
    lo, hi = R.wilson_interval(36, 36)
    assert lo == pytest.approx(36 / (36 + Z**2), abs=1e-12)
    assert hi == 1.0


def test_wilson_no_trials_and_bad_counts():
    assert all(math.isnan(v) for v in R.wilson_interval(0, 0))
    with pytest.raises(ValueError):
        R.wilson_interval(5, 4)
    with pytest.raises(ValueError):
        R.wilson_interval(-1, 4)


def test_wilson_z_is_used():
    assert R.wilson_interval(10, 36, z=1.0) == pytest.approx(closed_form(10, 36, z=1.0), abs=1e-12)


def test_format_rate():
    assert R.format_rate(10, 36) == "0.278 [0.16, 0.44] n=36"
    assert R.format_rate(0, 36) == "0.000 [0.00, 0.10] n=36"
    assert R.format_rate(0, 0) == "—"


def test_mcnemar_exact():
    assert R.mcnemar_exact(1, 6) == pytest.approx(0.125)  # 2 * (1 + 7) / 2**7
    assert R.mcnemar_exact(6, 1) == pytest.approx(0.125)
    assert R.mcnemar_exact(0, 5) == pytest.approx(0.0625)  # 2 / 2**5
    assert R.mcnemar_exact(10, 2) == pytest.approx(2 * (1 + 12 + 66) / 2**12)
    assert R.mcnemar_exact(3, 3) == 1.0  # capped
    assert R.mcnemar_exact(0, 0) == 1.0


def test_newcombe_difference_interval():
    # Newcombe (1998), Stat. Med. 17:873, example 56/70 - 48/80, method 10: 0.0524 to 0.3339
    lo, hi = R.difference_interval(56 / 70, R.wilson_interval(56, 70), 48 / 80, R.wilson_interval(48, 80))
    assert (lo, hi) == (pytest.approx(0.0524, abs=5e-5), pytest.approx(0.3339, abs=5e-5))


# ---------------------------------------------------------------------------------------------- tables


def test_ood_table_cells(records):
    table = R.ood_table(records)
    assert [row.key for row in table.rows] == ["openvla"]
    assert cells(table)["openvla"] == {
        "single/pear": "0.667 [0.21, 0.94] n=3",
        "single/mustard_bottle": "0.000 [0.00, 0.79] n=1",
        "single/tomato_soup_can": "—",
        "distractor/pear": "0.000 [0.00, 0.66] n=2",  # the errored success is a failure
        "distractor/mustard_bottle": "—",
        "distractor/tomato_soup_can": "—",
        "single": "0.500 [0.15, 0.85] n=4",
        "distractor": "0.000 [0.00, 0.66] n=2",
        "total": "0.333 [0.10, 0.70] n=6",
        "errors": "1",
    }
    assert any("1 episode(s) ended with an error" in note for note in table.notes)


def test_partial_table_grasp_definitions(records):
    ever = R.partial_table(records)
    assert cells(ever)["openvla"] == {"lift": "0.333 [0.10, 0.70] n=6", "grasp_grasped": "0.667 [0.30, 0.90] n=6",
                                      "errors": "1"}
    assert "`grasped`" in ever.caption
    consecutive = R.partial_table(records, grasp_metric="consecutive_grasp")
    assert cells(consecutive)["openvla"]["grasp_consecutive_grasp"] == "0.333 [0.10, 0.70] n=6"
    assert "`consecutive_grasp`" in consecutive.caption and "5 consecutive" in consecutive.caption
    with pytest.raises(UsageError):
        R.partial_table(records, grasp_metric="lifted")


def test_indomain_table_average(records):
    table = R.indomain_table(records)
    assert [row.key for row in table.rows] == ["rt-1-x", "octo-base", "revla-ds-gradual"]
    got = cells(table)
    assert got["revla-ds-gradual"] == {
        "horizontal": "0.500 [0.09, 0.91] n=2", "vertical": "1.000 [0.34, 1.00] n=2",
        "standing": "0.000 [0.00, 0.66] n=2",
        "average": "0.500 [0.19, 0.81] n=6",  # mean of 0.5, 1, 0 = pooled 3/6 since n is equal
        "errors": "0",
    }
    assert got["rt-1-x"]["average"] == "0.667 n=4"  # mean of 1, 0, 1; unequal n: no interval
    assert got["octo-base"]["standing"] == "—" and got["octo-base"]["average"] == "—"
    assert "mean of the orientation rates" in table.caption


def test_policy_order_and_display_names():
    rows = [rec(p, "single/pear/000", True) for p in
            ["zz-custom", "scripted", "revla-ds-gradual", "revla-d-gradual", "revla-ds-flip", "revla-d-flip",
             "openvla-fractal", "openvla", "octo-base", "rt-1-x"]]
    table = R.ood_table(pd.DataFrame(rows))
    assert [row.label for row in table.rows] == [
        "RT1-X", "Octo", "OpenVLA", "OpenVLA-fractal", "ReVLA (D flip)", "ReVLA (DS flip)", "ReVLA (D gradual)",
        "ReVLA (DS gradual)", "Scripted oracle", "zz-custom"]


def test_display_names_come_from_the_yaml_then_from_the_records():
    rows = [{**rec("openvla", "single/pear/000", True), "policy_display_name": "Renamed on the server"},
            {**rec("served-elsewhere", "single/pear/000", True), "policy_display_name": "Old name"},
            {**rec("served-elsewhere", "single/pear/001", True), "policy_display_name": "Served Elsewhere"},
            rec("zz-custom", "single/pear/000", True)]  # a record of an older version: no display name
    text = R.render_tables(pd.DataFrame(rows), tables=("II",))
    labels = [line.split(" | ")[0].lstrip("| ") for line in text.splitlines() if line.startswith("| ")][1:]
    assert labels == ["OpenVLA", "Served Elsewhere", "zz-custom"]  # the YAML's; else the latest record's


def test_missing_tables_and_cells_are_dashes(records):
    ood_only = records[records["policy"] == "openvla"]
    text = R.render_tables(ood_only)
    assert "### Table I." in text and "No records for this table." in text
    assert "In-domain vs OOD" not in text
    assert "In-domain vs OOD" not in R.render_tables(records)  # both kinds, but no policy has both
    row = md_rows(text, "Table II")[0]
    assert row[0] == "OpenVLA" and row[3] == "—" and row[5] == "—"
    assert " 0 " not in " ".join(row[1:-1])  # a missing cell is never printed as 0


def test_render_markdown_rows(records):
    text = R.render_tables(records)
    assert md_rows(text, "Table II")[0] == [
        "OpenVLA", "0.667 [0.21, 0.94] n=3", "0.000 [0.00, 0.79] n=1", "—", "0.000 [0.00, 0.66] n=2", "—", "—",
        "0.500 [0.15, 0.85] n=4", "0.000 [0.00, 0.66] n=2", "0.333 [0.10, 0.70] n=6", "1"]
    assert md_rows(text, "Table I.")[2][0] == "ReVLA (DS gradual)"
    assert text.index("### Table II") < text.index("### Table III") < text.index("### Table I.")
    assert "(paper" not in text


def test_paired_indomain_ood():
    rows = [rec("openvla", f"horizontal/{i:03d}", i < 2) for i in range(4)]
    rows += [rec("openvla", f"vertical/{i:03d}", i < 1) for i in range(4)]
    rows += [rec("openvla", f"standing/{i:03d}", i < 3) for i in range(4)]
    rows += [rec("openvla", f"single/pear/{i:03d}", i < 1) for i in range(6)]
    rows += [rec("octo-base", "single/pear/000", True)]  # OOD only: no row
    table = R.paired_indomain_ood(pd.DataFrame(rows))
    assert [row.key for row in table.rows] == ["openvla"]
    c = table.rows[0].cells
    assert c["in_domain"].text() == R.format_rate(6, 12)
    assert c["ood"].text() == R.format_rate(1, 6)
    lo, hi = R.difference_interval(1 / 6, R.wilson_interval(1, 6), 0.5, R.wilson_interval(6, 12))
    assert c["diff"].text() == f"-0.333 [{lo:+.2f}, {hi:+.2f}]"
    assert "In-domain vs OOD" in R.render_tables(pd.DataFrame(rows))
    paper = R.render([table], compare_paper=True)
    assert "(paper 0.177)" in paper and "(paper 0.162)" in paper and "(paper -0.015)" in paper


def test_paired_policies_mcnemar():
    a_b = [(True, False)] + [(False, True)] * 6 + [(True, True)] + [(False, False)] * 2
    rows = []
    for i, (a, b) in enumerate(a_b):
        rows += [rec("openvla", f"single/pear/{i:03d}", a), rec("revla-ds-gradual", f"single/pear/{i:03d}", b)]
    rows.append(rec("revla-ds-gradual", "single/pear/099", True))  # not run by openvla: not paired
    table = R.paired_policies(pd.DataFrame(rows), "openvla", "revla-ds-gradual")
    assert [row.key for row in table.rows] == ["ood"]
    assert cells(table)["ood"] == {
        "rate_a": "0.200 [0.06, 0.51] n=10", "rate_b": "0.700 [0.40, 0.89] n=10", "diff": "-0.500",
        "a_only": "1", "b_only": "6", "p": "0.125",
    }
    text = R.render_tables(pd.DataFrame(rows), tables=(), pair=("openvla", "revla-ds-gradual"))
    assert md_rows(text, "Paired")[0][-3:] == ["1", "6", "0.125"]
    with pytest.raises(UsageError):
        R.paired_policies(pd.DataFrame(rows), "openvla", "openvla")
    none = R.paired_policies(pd.DataFrame(rows), "openvla", "octo-base")
    assert none.rows == [] and "No episode" in R.render([none])


# ---------------------------------------------------------------------------------------------- paper data

# The paper's numbers, typed from the paper (Dey et al. 2024, arXiv 2409.15250; docs/protocol.md), as published.
PUBLISHED_II = {
    "RT1-X": "0.222 0.000 0.118 0.167 0.000 0.059 0.113 0.075 0.094",
    "Octo": "0.000 0.000 0.000 0.000 0.000 0.000 0.000 0.000 0.000",
    "OpenVLA": "0.194 0.083 0.389 0.056 0.028 0.222 0.222 0.102 0.162",
    "OpenVLA-fractal": "0.139 0.028 0.389 0.056 0.028 0.167 0.185 0.084 0.135",
    "ReVLA (D flip)": "0.306 0.056 0.306 0.222 0.000 0.389 0.223 0.204 0.213",
    "ReVLA (DS flip)": "0.440 0.194 0.361 0.500 0.083 0.139 0.330 0.241 0.287",
    "ReVLA (D gradual)": "0.222 0.139 0.556 0.167 0.000 0.472 0.306 0.213 0.259",
    "ReVLA (DS gradual)": "0.389 0.110 0.528 0.306 0.110 0.220 0.340 0.213 0.278",
}
PUBLISHED_III = {"OpenVLA": "0.162 0.348", "OpenVLA-fractal": "0.135 0.317", "ReVLA (flip)": "0.287 0.495",
                 "ReVLA (gradual)": "0.278 0.579"}
PUBLISHED_I = {
    "RT-1": "0.969 0.900 0.710 0.857", "RT-1-X": "0.860 0.790 0.480 0.710", "Octo-Base": "0.210 0.210 0.090 0.170",
    "OpenVLA": "0.310 0.030 0.190 0.177", "OpenVLA-fractal": "0.655 0.135 0.295 0.361",
    "ReVLA (flip)": "0.5475 0.357 0.726 0.544", "ReVLA (gradual)": "0.600 0.413 0.792 0.600",
}
PUBLISHED_I_VARIANT = {
    "RT-1": "0.969 0.760 0.964 0.897", "RT-1-X": "0.569 0.204 0.698 0.490", "Octo-Base": "0.005 0.000 0.013 0.006",
    "OpenVLA": "0.644 0.218 0.729 0.530", "OpenVLA-fractal": "0.483 0.231 0.368 0.361",
    "ReVLA (flip)": "0.360 0.422 0.469 0.417", "ReVLA (gradual)": "0.483 0.469 0.610 0.521",
}


@pytest.mark.parametrize("table, published", [("II", PUBLISHED_II), ("III", PUBLISHED_III), ("I", PUBLISHED_I),
                                              ("I-variant", PUBLISHED_I_VARIANT)])
def test_paper_csvs_hold_the_published_strings(table, published):
    df = R.load_paper(table)
    got = {row["paper_label"]: " ".join(row[c] for c in R.value_columns(table)) for _, row in df.iterrows()}
    assert got == published
    assert (df["source"].str.startswith("Dey et al. 2024, arXiv 2409.15250")).all()


def test_paper_policy_mapping():
    assert dict(zip(*R.load_paper("III")[["paper_label", "policy"]].T.values)) == {
        "OpenVLA": "openvla", "OpenVLA-fractal": "openvla-fractal", "ReVLA (flip)": "revla-ds-flip",
        "ReVLA (gradual)": "revla-ds-gradual"}
    t1 = R.load_paper("I").set_index("paper_label")
    assert t1.loc["RT-1", "policy"] == "" and t1.loc["RT-1-X", "policy"] == "rt-1-x"
    # Table III's ReVLA rows are identified by value: their lift is the Table II total of the DS rows
    t2 = R.load_paper("II").set_index("policy")
    for _, row in R.load_paper("III").iterrows():
        assert t2.loc[row["policy"], "total"] == row["lift"]
    from ood_bench.policies import list_policies

    assert set(R.load_paper("II")["policy"]) <= set(list_policies())  # every mapped row names a configured policy


def all_cells_records():
    """One episode in every cell for every policy mapped in the paper."""
    rows = []
    from ood_bench.policies import list_policies

    for policy in list_policies():
        for cell in R.ood_cells():
            rows.append(rec(policy, f"{cell.suite}/{cell.target}/000", False))
        rows += [rec(policy, f"{o}/000", True) for o in ORIENTATIONS]
    return pd.DataFrame(rows)


def test_compare_paper_shows_published_values_exactly():
    df = all_cells_records()
    text = R.render_tables(df, compare_paper=True)
    t2 = md_rows(text, "Table II")
    ds_flip = next(r for r in t2 if r[0] == "ReVLA (DS flip)")
    assert ds_flip[1] == "0.000 [0.00, 0.79] n=1 (paper 0.440)"
    assert ds_flip[9] == "0.000 [0.00, 0.39] n=6 (paper 0.287)"
    rt1x = next(r for r in t2 if r[0] == "RT1-X")
    assert rt1x[3].endswith("(paper 0.118)")
    t1 = md_rows(text, "Table I.")
    assert next(r for r in t1 if r[0] == "ReVLA (DS flip)")[1].endswith("(paper 0.5475)")
    assert next(r for r in t1 if r[0] == "Scripted oracle")[1] == "1.000 [0.21, 1.00] n=1"
    assert "not a multiple of 1/36" in text and "RT1-X single tomato 0.118" in text
    assert re.search(r"No published row for [^.]*Scripted oracle", text)
    no_tomato = R.render_tables(all_cells_records().query("target != 'tomato_soup_can'"), compare_paper=True)
    assert next(r for r in md_rows(no_tomato, "Table II") if r[0] == "OpenVLA")[3] == "— (paper 0.389)"
    assert "rt-1-15pct" in text  # the RT-1-X row's note
    # every published value of a mapped row appears beside ours, as published (csv keeps them as strings)
    out = pd.read_csv(io.StringIO(R.render_tables(df, fmt="csv", compare_paper=True)), dtype=str,
                      keep_default_na=False)
    for table in ("II", "III", "I"):
        paper = R.load_paper(table)
        for _, row in paper[paper["policy"] != ""].iterrows():
            for col in R.value_columns(table):
                key = "grasp_grasped" if col == "grasp" else col
                got = out[(out["table"] == table) & (out["row"] == row["policy"]) & (out["column"] == key)]
                assert got["paper"].tolist() == [row[col]]


def test_paper_columns_only_with_compare(records):
    out = pd.read_csv(io.StringIO(R.render_tables(records, fmt="csv")))
    assert out["paper"].isna().all()


# ---------------------------------------------------------------------------------------------- formats


def test_csv_parses(records):
    out = pd.read_csv(io.StringIO(R.render_tables(records, fmt="csv")))
    assert list(out.columns) == R.CSV_COLUMNS
    assert set(out["table"]) == {"II", "III", "I"}
    cell = out[(out["table"] == "II") & (out["row"] == "openvla") & (out["column"] == "single/pear")].iloc[0]
    assert (cell["k"], cell["n"]) == (2, 3)
    assert cell["value"] == pytest.approx(2 / 3)
    assert (cell["ci_lo"], cell["ci_hi"]) == pytest.approx(R.wilson_interval(2, 3))
    missing = out[(out["table"] == "II") & (out["row"] == "openvla") & (out["column"] == "single/tomato_soup_can")].iloc[0]
    assert pd.isna(missing["value"]) and pd.isna(missing["n"])
    errors = out[(out["table"] == "II") & (out["column"] == "errors")]
    assert errors["value"].tolist() == [1]


def test_latex_parses(records):
    text = R.render_tables(records, fmt="latex", compare_paper=True)
    assert text.count(r"\begin{table}") == text.count(r"\end{table}") == 3
    assert text.count(r"\begin{tabular}") == text.count(r"\end{tabular}") == 3
    assert r"95\% Wilson" in text
    assert re.search(r"(?<!\\)[_%&#$]", text.replace(" & ", " ")) is None  # specials are escaped
    for block in text.split(r"\begin{tabular}")[1:]:
        spec, body = block.split("}", 1)
        ncols = len(spec.lstrip("{"))
        rows = [line for line in body.split(r"\end{tabular}")[0].splitlines() if line.endswith(r"\\")]
        assert rows and all(len(re.findall(r"(?<!\\)&", line)) == ncols - 1 for line in rows)
    assert r"\texttt{consecutive\_grasp}" in R.render_tables(records, fmt="latex", tables=("III",),
                                                             grasp_metric="consecutive_grasp")
    assert "---" in text  # the missing cells


def test_bad_arguments(records):
    with pytest.raises(UsageError):
        R.render_tables(records, fmt="html")
    with pytest.raises(UsageError):
        R.render_tables(records, tables=("IV",))
    assert R.render_tables(records, fmt="text") == R.render_tables(records, fmt="markdown")


def test_cell_parts_are_the_pieces_of_its_text():
    cell = R.Cell.rate(10, 36, paper="0.278")
    parts = cell.parts()
    assert parts == {"value": "0.278", "interval": "[0.16, 0.44]", "n": "n=36", "paper": "0.278"}
    assert cell.text(compare_paper=True) == "0.278 [0.16, 0.44] n=36 (paper 0.278)"
    assert R.Cell(paper="0.1").parts() == {"value": "—", "interval": "", "n": "", "paper": "0.1"}
    assert R.Cell(3.0, "count").parts()["value"] == "3" and R.Cell(0.0001, "p").parts()["value"] == "<0.001"
    assert R.Cell.published("0.440").parts()["value"] == "0.440"
