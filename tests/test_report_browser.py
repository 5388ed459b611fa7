"""The report of a small real run, opened from disk in headless Chromium (Debian's `chromium`) with no
network: the tables, figures and episode grid are there, the filters work, and clicking an episode shows
its record and plays its video."""

from __future__ import annotations

import json

import pytest
from cliutil import ood_bench

from ood_bench.report.browser import HeadlessChromium, load_report

pytestmark = pytest.mark.slow
SCRIPTED = ["single/pear/004", "horizontal/012"]
FAILING = "distractor/pear/000"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A scripted run of two episodes (with videos) and a policy that raises on a third, and their report."""
    root = tmp_path_factory.mktemp("report")
    results = root / "results"
    proc = ood_bench("run", "--suite", "all", "--episodes", *SCRIPTED, "--video", "--results-dir", results, "--quiet")
    assert proc.returncode == 0, proc.stderr
    policies = root / "policies"
    policies.mkdir()
    (policies / "raises.yaml").write_text("name: raises\ndisplay_name: Raises\nadapter: 'faulty_policies:RaisingPolicy'\n"
                                          "checkpoint: null\n")
    proc = ood_bench("run", "--policy", "raises", "--episodes", FAILING, "--max-steps", "4", "--results-dir", results,
                     "--quiet", env={"OOD_BENCH_POLICY_DIR": str(policies)})
    assert proc.returncode == 0, proc.stderr
    proc = ood_bench("report", "--results-dir", results, "--out", root / "report", "--compare-paper")
    assert proc.returncode == 0, proc.stderr
    return root / "report" / "index.html"


@pytest.fixture(scope="module")
def page(report):
    with HeadlessChromium(width=1280, height=900) as browser:
        load_report(browser, report)
        yield browser


def visible_tiles(page) -> list[tuple[str, str]]:
    """(episode id, outcome) of every tile shown."""
    return [tuple(t) for t in page.evaluate("Array.from(document.querySelectorAll('.tile')).filter(t => t.offsetParent !== null)"
                         ".map(t => [t.title.split(':')[0], t.dataset.outcome])")]


def choose(page, name, value):
    page.evaluate(f"(() => {{ const s = document.querySelector('select[name={name}]'); s.value = {json.dumps(value)};"
                  f" s.dispatchEvent(new Event('change')); }})()")


def test_the_page_loads_from_disk_with_no_network(page, report):
    assert page.errors == [] and page.failed == []
    assert page.network_requests() == []
    assert page.requests[0] == report.resolve().as_uri()
    broken = page.evaluate("Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src)")
    assert broken == []


def test_tables_figures_and_episode_grid_are_shown(page):
    tables = page.evaluate("Array.from(document.querySelectorAll('article.result-table')).map(a => "
                           "[a.id, a.querySelectorAll('tbody tr').length])")
    assert dict(tables) == {"table-II": 2, "table-III": 2, "table-I": 1, "table-in-domain-vs-ood": 1}
    rows = page.evaluate("Array.from(document.querySelectorAll('#table-II tbody tr')).map(r => r.innerText)")
    scripted = next(r for r in rows if r.startswith("Scripted oracle"))
    assert "1.000\n[0.21, 1.00] n=1" in scripted  # a rate with its Wilson interval and n
    figures = page.evaluate("Array.from(document.querySelectorAll('figure.chart img')).map(i => "
                            "[i.getAttribute('src'), i.naturalWidth, i.getBoundingClientRect().width])")
    assert [f[0] for f in figures] == ["figures/ood_success.svg", "figures/ood_lift_vs_grasp.svg",
                                       "figures/indomain_vs_ood.svg"]
    assert all(natural > 300 and shown > 300 for _, natural, shown in figures)
    tiles = visible_tiles(page)
    assert sorted(tiles) == sorted([(e, "success") for e in SCRIPTED] + [(FAILING, "error")])
    frames = page.evaluate("Array.from(document.querySelectorAll('.tile img')).map(i => [i.naturalWidth, i.naturalHeight])")
    assert frames == [[320, 256]] * 3
    assert page.evaluate("document.getElementById('episode-count').textContent") == "3 of 3 episodes"
    runs = page.evaluate("document.getElementById('runs').innerText")
    assert "model exploded" in runs and "sapien 3.0.3" in runs and "wall time" in runs
    # each run's protocol: the benchmark's, and the failing run's with its --max-steps
    assert "513 Hz sim, 3 Hz control, 80 steps" in runs and "513 Hz sim, 3 Hz control, 4 steps" in runs


def test_filters_show_only_the_matching_episodes(page):
    choose(page, "outcome", "error")
    assert visible_tiles(page) == [(FAILING, "error")]
    assert page.evaluate("document.getElementById('episode-count').textContent") == "1 of 3 episodes"
    choose(page, "suite", "horizontal")
    assert visible_tiles(page) == []
    choose(page, "outcome", "")
    assert visible_tiles(page) == [("horizontal/012", "success")]
    choose(page, "suite", "")
    choose(page, "policy", "scripted")
    assert sorted(t[0] for t in visible_tiles(page)) == sorted(SCRIPTED)
    choose(page, "policy", "")
    assert len(visible_tiles(page)) == 3


def test_clicking_an_episode_shows_its_record_and_plays_its_video(page):
    page.evaluate("document.querySelector('.tile[title^=\"single/pear/004\"]').click()")
    assert page.evaluate("document.getElementById('episode-dialog').open") is True
    assert page.evaluate("document.getElementById('episode-title').textContent").startswith("single/pear/004")
    record = dict(page.evaluate("Array.from(document.querySelectorAll('#episode-record tr')).map(r => "
                                "[r.cells[0].textContent, r.cells[1].textContent])"))
    assert record["episode_id"] == "single/pear/004" and record["success"] == "true" and record["prompt"] == "pick pear"
    # the H.264 video: its metadata loads and it plays (the first frame and one per step, at 3 fps; the oracle
    # ends the episode before the horizon once it has held the pear up)
    duration = page.wait_for("(() => { const v = document.querySelector('#episode-media video');"
                             " return v && v.readyState >= 1 && !v.error && v.duration; })()")
    steps = int(record["steps"])
    assert steps < 80 and duration == pytest.approx((steps + 1) / 3, abs=0.5)
    page.evaluate("(() => { const v = document.querySelector('#episode-media video'); v.muted = true;"
                  " return v.play().then(() => true); })()")
    page.wait_for("document.querySelector('#episode-media video').currentTime > 0.3", timeout=20)
    # the next shown episode, then the dialog closes
    page.evaluate("document.querySelector('#episode-dialog [data-step=\"1\"]').click()")
    assert not page.evaluate("document.getElementById('episode-title').textContent").startswith("single/pear/004")
    page.evaluate("document.querySelector('#episode-dialog button[value=close]').click()")
    assert page.evaluate("document.getElementById('episode-dialog').open") is False
    assert page.errors == []


def test_screenshot_of_the_page(report, output_dir):
    from PIL import Image

    out = output_dir / "report_page.png"
    proc = ood_bench("report", "--results-dir", report.parent.parent / "results", "--out", report.parent,
                     "--screenshot", out)
    assert proc.returncode == 0, proc.stderr
    with Image.open(out) as image:
        assert image.width == 1280 and image.height > 1500
