"""`ood-bench report` on records written as the runner writes them: the page's tables, figures, episode
browser and run summary, the figures' intervals and colours, and the report folder's safety rules."""

from __future__ import annotations

import json
import os
import re
from html.parser import HTMLParser

import numpy as np
import pytest
from cliutil import one_line_error, ood_bench
from recordkit import rec

from ood_bench import results as R
from ood_bench.benchmark.errors import UsageError
from ood_bench.benchmark.records import RunStore, frame_path, video_path
from ood_bench.report import build_report, figures
from ood_bench.report.runs import outcome
from ood_bench.run.media import save_thumbnail

OPENVLA = [
    rec("openvla", "single/pear/000", True),
    rec("openvla", "single/pear/001", False, grasped=True),  # grasp only
    rec("openvla", "single/tomato_soup_can/000", False),
    rec("openvla", "distractor/pear/000", False, error="policy: RuntimeError: model exploded"),
    rec("openvla", "horizontal/000", True),
    rec("openvla", "vertical/000", False),
    rec("openvla", "standing/000", True),
]
REVLA = [
    rec("revla-ds-gradual", "single/pear/000", True),
    rec("revla-ds-gradual", "distractor/mustard_bottle/003", True),
    rec("revla-ds-gradual", "distractor/tomato_soup_can/007", False),
]


BENCHMARK_PROTOCOL = dict(sim_freq=513, control_freq=3, max_episode_steps=80)


def write_run(root, name, policy, records, video_for=(), protocol=BENCHMARK_PROTOCOL, display_name=None, address=None,
              obs_mode="rgb+segmentation", session=None):
    """A run folder as the runner writes it (run.json with the policy and its protocol, records, frames)."""
    store = RunStore(root / name)
    about_policy = dict(policy=policy, policy_display_name=display_name or R.Reference.load().name(policy),
                        policy_address=address)
    meta = dict(run_id=name, **about_policy, suite="all", selection={}, episodes=[r["episode_id"] for r in records],
                policy_config={"name": policy, "checkpoint": f"hub/{policy}", "unnorm_key": "fractal20220817_data"},
                protocol=protocol, max_steps=protocol["max_episode_steps"],
                versions={"python": "3.11.7", "sapien": "3.0.3", "torch": None})
    store.open(meta)
    rng = np.random.default_rng(0)
    for r in records:
        r = {**r, **about_policy, "run_id": name, "render_backend": "sapien 3.0.3 render on cpu", "obs_mode": obs_mode,
             "sim_freq": protocol["sim_freq"], "control_freq": protocol["control_freq"],
             "max_steps": protocol["max_episode_steps"], "traceback": "Traceback: boom" if r["error"] else None}
        store.append(r)
        save_thumbnail(frame_path(store.folder, r["episode_id"]), rng.integers(0, 255, (512, 640, 3), dtype=np.uint8))
        if r["episode_id"] in video_for:
            video_path(store.folder, r["episode_id"]).parent.mkdir(parents=True, exist_ok=True)
            video_path(store.folder, r["episode_id"]).write_bytes(b"not really a video")
    store.add_session(session or dict(started="2026-01-01T00:00:00+00:00", seconds=123.4, episodes=len(records),
                                      workers=2))
    return store.folder


@pytest.fixture
def results(tmp_path):
    root = tmp_path / "results"
    write_run(root, "openvla__all", "openvla", OPENVLA, video_for=("single/pear/000",))
    write_run(root, "revla__ood", "revla-ds-gradual", REVLA)
    return root


class Elements(HTMLParser):
    """Every start tag with its attributes, and the page's text."""

    def __init__(self, html):
        super().__init__()
        self.tags, self.text, self.scripts, self._in_script = [], [], [], None
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag == "script":
            self._in_script = dict(attrs)

    def handle_endtag(self, tag):
        if tag == "script":
            self._in_script = None

    def handle_data(self, data):
        if self._in_script is not None:
            self.scripts.append((self._in_script, data))
        else:
            self.text.append(data)

    def find(self, tag=None, cls=None, **attrs):
        return [a for t, a in self.tags if (tag is None or t == tag) and (cls is None or cls in a.get("class", "").split())
                and all(a.get(k.replace("_", "-")) == v for k, v in attrs.items())]

    def options(self, select_name):
        """The option values of the select named ``select_name``."""
        out, current = [], None
        for tag, attrs in self.tags:
            if tag == "select":
                current = attrs.get("name")
            elif tag == "option" and current == select_name:
                out.append(attrs.get("value"))
        return out

    def all_text(self):
        return re.sub(r"\s+", " ", " ".join(self.text))


def page_of(report) -> Elements:
    return Elements(report.index.read_text())


def test_the_page_has_the_tables_figures_episodes_and_runs(results, tmp_path):
    report = build_report(results, tmp_path / "report")
    page = page_of(report)
    text = page.all_text()
    for key in ("II", "III", "I", "in-domain-vs-ood"):
        assert page.find("article", id=f"table-{key}"), key
    # the cells are the results package's, with their Wilson intervals
    assert R.Cell.rate(1, 2).text() in text  # openvla single pear: 1 of 2
    assert "1.000 [0.21, 1.00] n=1" in text  # revla single pear
    figs = page.find("img", cls=None)
    svgs = [a["src"] for a in figs if a["src"].startswith("figures/")]
    assert svgs == ["figures/ood_success.svg", "figures/ood_lift_vs_grasp.svg", "figures/indomain_vs_ood.svg"]
    for src in svgs:
        assert (report.index.parent / src).stat().st_size > 5000
        assert (report.index.parent / src.replace(".svg", ".png")).read_bytes()[:4] == b"\x89PNG"
    tiles = page.find("button", cls="tile")
    assert len(tiles) == len(OPENVLA) + len(REVLA) == report.episodes
    by_id = {(t["title"].split(":")[0], t["data-policy"]): t for t in tiles}
    assert by_id["single/pear/001", "openvla"]["data-outcome"] == "grasp"
    assert "outcome-error" in by_id["distractor/pear/000", "openvla"]["class"]
    assert by_id["distractor/mustard_bottle/003", "revla-ds-gradual"]["data-suite"] == "distractor"
    assert by_id["distractor/mustard_bottle/003", "revla-ds-gradual"]["data-target"] == "mustard_bottle"
    assert {t["data-texture"] for t in tiles} == {"none"}
    # the filters offer what is there, in the benchmark's order
    assert page.options("suite") == ["", "horizontal", "vertical", "standing", "single", "distractor"]
    assert page.options("policy") == ["", "openvla", "revla-ds-gradual"]
    assert page.options("outcome") == ["", "success", "grasp", "failure", "error"]
    # the run summary: wall time, protocol, config, versions and each error with its reason
    assert "123 s in 1 session (2 workers)" in text and "hub/openvla" in text and "not installed" in text
    assert "protocol 513 Hz sim, 3 Hz control, 80 steps" in text and "served from" not in text
    assert "policy: RuntimeError: model exploded" in text and "Traceback: boom" in text


def test_episode_media_are_linked_and_listed_for_the_script(results, tmp_path):
    out = tmp_path / "report"
    build_report(results, out)
    page = Elements((out / "index.html").read_text())
    (data,) = [json.loads(body) for attrs, body in page.scripts if attrs.get("id") == "episode-data"]
    assert len(data["episodes"]) == 10 and data["names"]["revla-ds-gradual"] == "ReVLA (DS gradual)"
    for episode in data["episodes"]:
        source = frame_path(results / episode["run"], episode["record"]["episode_id"])
        linked = out / episode["frame"]
        assert linked.read_bytes() == source.read_bytes() and os.path.samefile(linked, source)
        assert "policy_config" not in episode["record"] and "versions" not in episode["record"]  # once per run
    with_video = [e for e in data["episodes"] if e["video"]]
    assert [e["record"]["episode_id"] for e in with_video] == ["single/pear/000"]
    assert with_video[0]["video"] == "media/openvla__all/videos/single__pear__000.mp4"
    script = next(body for attrs, body in page.scripts if not attrs)
    assert "fetch(" not in script and "http" not in script  # nothing from the network


def test_a_served_policy_is_shown_as_itself_with_its_protocol(results, tmp_path):
    """A run through remote:// is the served policy's (recorded under its name, display name and protocol, the
    address a field of its own): the report shows it so, even with no YAML of that policy on this side."""
    address = "remote://gpu-box:8765"
    served = [rec("counting-a", "single/pear/000", True), rec("counting-a", "single/pear/001", False)]
    write_run(results, "counting-a__single", "counting-a", served, display_name="Counting A", address=address,
              protocol=dict(sim_freq=501, control_freq=3, max_episode_steps=60))
    report = build_report(results, tmp_path / "report")
    page = page_of(report)
    (data,) = [json.loads(body) for attrs, body in page.scripts if attrs.get("id") == "episode-data"]
    assert data["names"]["counting-a"] == "Counting A"
    assert page.options("policy") == ["", "openvla", "revla-ds-gradual", "counting-a"]
    html = report.index.read_text()
    tables = section_text(html, "tables")
    assert "Counting A 0.500 [0.09, 0.91] n=2" in tables and "remote://" not in tables
    runs = run_summaries(html)
    assert f"served from {address}" in runs["counting-a__single"]
    assert "protocol 501 Hz sim, 3 Hz control, 60 steps" in runs["counting-a__single"]
    assert "protocol 513 Hz sim, 3 Hz control, 80 steps" in runs["openvla__all"]
    assert "served from" not in runs["openvla__all"]


def test_a_run_says_how_it_was_rendered_and_executed(results, tmp_path):
    episodes = [rec("scripted", "single/pear/000", True), rec("scripted", "single/pear/001", True)]
    write_run(results, "scripted__single", "scripted", episodes, obs_mode="state_dict",
              session=dict(started="2026-01-01T00:00:00+00:00", seconds=60.0, episodes=2, workers=8, executor="ray"))
    runs = run_summaries(build_report(results, tmp_path / "report").index.read_text())
    assert "rendering physics only (the first frame rendered once)" in runs["scripted__single"]
    assert "wall time 60 s in 1 session (8 workers, ray)" in runs["scripted__single"]
    assert "rendering the camera rendered at every step" in runs["openvla__all"]
    assert "(2 workers)" in runs["openvla__all"]


def run_summaries(html: str) -> dict[str, str]:
    """Each run's summary on the page, by run id: its text up to its software versions, white space folded."""
    blocks = section_text(html, "runs", folded=False).split('<details class="run" id="run-')[1:]
    return {b.split('"', 1)[0]: Elements(b.split("<h4>Software versions", 1)[0]).all_text() for b in blocks}


def section_text(html: str, section_id: str, folded: bool = True) -> str:
    """The text of the page's ``<section id=...>``, white space folded (or its HTML, ``folded=False``)."""
    body = html.split(f'<section id="{section_id}">', 1)[1].split("</section>", 1)[0]
    return Elements(body).all_text().strip() if folded else body


def test_compare_paper_puts_the_published_values_beside_ours(results, tmp_path):
    plain = page_of(build_report(results, tmp_path / "plain"))
    assert not plain.find("span", cls="paper")
    paper = page_of(build_report(results, tmp_path / "paper", compare_paper=True))
    published = R.load_paper("II").set_index("policy").loc["openvla", "single/pear"]
    assert f"paper {published}" in paper.all_text()
    assert "Dey et al. 2024" in paper.all_text()


def test_policy_filter_and_grasp_metric(results, tmp_path):
    report = build_report(results, tmp_path / "report", policies=["openvla"], grasp_metric="consecutive_grasp")
    page = page_of(report)
    assert report.episodes == len(OPENVLA) and page.options("policy") == []  # one policy: no filter
    assert {t["data-outcome"] for t in page.find("button", cls="tile")} == {"success", "failure", "error"}
    with pytest.raises(UsageError, match="no records of policy octo-base"):
        build_report(results, tmp_path / "other", policies=["octo-base"])


def test_outcome_of_a_record():
    assert outcome({"success": True, "grasped": True, "error": ""}) == "success"
    assert outcome({"success": False, "grasped": True, "error": ""}) == "grasp"
    assert outcome({"success": False, "grasped": True, "consecutive_grasp": False, "error": ""},
                   "consecutive_grasp") == "failure"
    assert outcome({"success": True, "grasped": True, "error": "simulator: boom"}) == "error"


def test_figures_have_labelled_axes_intervals_and_one_colour_per_policy(results, tmp_path):
    from ood_bench.benchmark.records import load_records

    records = load_records(results)
    tables = {t.key: t for t in R.build_tables(records)}
    policies = ["openvla", "revla-ds-gradual"]
    colours = figures.policy_colours(policies)
    names = {p: R.Reference.load().name(p) for p in policies}
    charts = [figures.ood_chart(tables["II"]), figures.partial_chart(tables["III"]),
              figures.indomain_ood_chart(tables["I"], tables["II"])]
    for chart in charts:
        for compare in (False, True):
            fig = figures.draw(chart, policies, names, colours, compare_paper=compare)
            (ax,) = fig.axes
            assert ax.get_ylabel() and ax.get_title(loc="left") == chart.title
            assert [t.get_text() for t in ax.get_xticklabels()] == [g.label for g in chart.groups]
            cells = [(p, g.cells.get(p, R.Cell())) for g in chart.groups for p in policies]
            ours = [(p, c) for p, c in cells if c.value is not None]
            hatched = [b for b in ax.patches if b.get_hatch()]
            solid = [b for b in ax.patches if not b.get_hatch()]
            assert [b.get_facecolor() for b in solid] == [_rgba(colours[p]) for p, _ in ours]
            assert [b.get_height() for b in solid] == pytest.approx([c.value for _, c in ours])
            with_interval = [c for _, c in ours if not np.isnan(c.lo)]
            assert len(ax.containers) - len(solid) - len(hatched) == len(with_interval)  # bars + error bars
            assert len(hatched) == (sum(bool(c.paper) for _, c in cells) if compare else 0)
            legend = [t.get_text() for t in ax.get_legend().get_texts()]
            assert legend[:2] == ["OpenVLA", "ReVLA (DS gradual)"] and "95% Wilson interval" in legend


def _rgba(hex_colour):
    from matplotlib.colors import to_rgba

    return to_rgba(hex_colour)


def test_the_report_folder_is_replaced_but_nothing_else_is(results, tmp_path):
    out = tmp_path / "report"
    build_report(results, out)
    stale = out / "media" / "old_run" / "frames" / "x.jpg"
    stale.parent.mkdir(parents=True)
    stale.write_bytes(b"x")
    (out / "notes.txt").write_text("mine")
    build_report(results, out)  # a report folder: rewritten, its media replaced, other files kept
    assert not stale.exists() and (out / "notes.txt").read_text() == "mine"
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("keep me")
    with pytest.raises(UsageError, match="holds no ood-bench report"):
        build_report(results, foreign)
    with pytest.raises(UsageError, match="is the results folder"):
        build_report(results, results)
    with pytest.raises(UsageError, match="cannot write the report to .*thesis.tex/page: Not a directory"):
        build_report(results, foreign / "thesis.tex" / "page")
    assert (foreign / "thesis.tex").read_text() == "keep me"


def test_cli_report(results, tmp_path):
    proc = ood_bench("report", "--results-dir", results, "--out", tmp_path / "page", "--compare-paper")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(str(tmp_path / "page" / "index.html")) and "10 episodes of 2 run(s)" in proc.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "no records under" in one_line_error(ood_bench("report", "--results-dir", empty, "--out", tmp_path / "x"))
    assert "no records of policy" in one_line_error(ood_bench("report", "--results-dir", results, "--policy", "octo-base"))
