"""The probe's results as a static page (``<out>/index.html``, beside figure.png, probe.json and probe.csv).

``section_html(results, figure_url)`` is the page's body on its own: what a page of ``ood-bench report`` embeds
when probe results are present (``report_section(out)`` reads them from a results folder).
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from .dataset import figure_samples
from .figure import draw_figure
from .metrics import ALL_SUITES
from .targets import Targets, resize_area

RESULTS, TABLE, PREDICTIONS, FIGURE = "probe.json", "probe.csv", "predictions", "figure.png"
STYLE = ("body{font-family:sans-serif;margin:2em;max-width:75em}table{border-collapse:collapse;margin:1em 0}"
         "td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}th{background:#f4f4f4}"
         "td:first-child,th:first-child{text-align:left}img{max-width:100%}")


def write_page(out: Path, dataset) -> Path:
    out = Path(out)
    results = json.loads((out / RESULTS).read_text())
    runs = list(results["runs"].values())
    shown = figure_samples(dataset)
    rows = []
    for sample in shown:
        data = dict(dataset.load(sample), id=sample["id"])
        truth = Targets.of(data, (224, 224)).log_depth
        predictions = []
        for run in runs:
            path = out / PREDICTIONS / f"{run['key']}.npz"
            with np.load(path) as saved:
                predictions.append(saved[sample["id"]] if sample["id"] in saved.files else None)
        rows.append(dict(label=f"{sample['suite']}: {sample['episode_id']}, step {sample['step']}",
                         rgb=resize_area(data["rgb"], (224, 224)), truth=truth, predictions=predictions))
    draw_figure(out / FIGURE, rows, [f"{r['label']} ({r['head']})" for r in runs])
    page = (f"<!doctype html><html><head><meta charset='utf-8'><meta name='generator' content='ood-bench probe'>"
            f"<title>Depth probe</title><style>{STYLE}</style></head><body>{section_html(results, FIGURE)}"
            f"<p><a href='{RESULTS}'>{RESULTS}</a> · <a href='{TABLE}'>{TABLE}</a></p></body></html>\n")
    (out / "index.html").write_text(page, encoding="utf-8")
    return out / "index.html"


def _cell(metrics: dict, key: str) -> str:
    value = metrics.get(key)
    return "—" if value is None else f"{value:.3f}"


def section_html(results: dict, figure_url: str | None) -> str:
    """The results table(s) and the figure, as an HTML fragment."""
    runs = list(results["runs"].values())
    settings = results["dataset"]["settings"]
    suites = [s for s in settings["suites"] if any(s in r["test"] for r in runs)]
    esc = html.escape
    head = "".join(f"<th>{esc(s)}</th>" for s in suites)
    lines = ["<h2>Depth probe (ReVLA Fig. 3) on the benchmark's scenes</h2>",
             f"<p>{len(runs)} encoder(s); held-out episodes of {esc(', '.join(settings['suites']))} "
             f"({settings['episodes_per_suite']} drawn per suite, seed {settings['seed']}, steps "
             f"{esc(' '.join(map(str, settings['steps'])))}). δ&lt;1.25 per suite over every cell with depth; then "
             f"all suites: δ&lt;1.25, AbsRel, RMSE (m), and δ&lt;1.25 on the cells showing the robot or objects.</p>",
             f"<table><tr><th>encoder</th><th>head</th><th>blocks</th>{head}<th>δ&lt;1.25</th><th>AbsRel</th>"
             f"<th>RMSE</th><th>δ&lt;1.25 rendered</th></tr>"]
    for r in runs:
        overall = r["test"][ALL_SUITES]
        per_suite = "".join(f"<td>{_cell(r['test'].get(s, {}).get('all', {}), 'delta1')}</td>" for s in suites)
        lines.append(f"<tr><td>{esc(r['label'])}</td><td>{esc(r['head'])}</td>"
                     f"<td>{esc(' '.join(map(str, r['blocks_read'])))}</td>{per_suite}"
                     f"<td>{_cell(overall['all'], 'delta1')}</td><td>{_cell(overall['all'], 'absrel')}</td>"
                     f"<td>{_cell(overall['all'], 'rmse')}</td><td>{_cell(overall['rendered'], 'delta1')}</td></tr>")
    lines.append("</table>")
    if figure_url:
        lines.append(f"<p><img src='{esc(figure_url)}' alt='input, ground truth and each encoder's predicted depth'>"
                     f"</p>")
    return "\n".join(lines)


def report_section(out) -> dict | None:
    """The probe section of a report page, or None when ``out`` holds no probe results: ``html`` (the figure
    linked as ``probe/figure.png``) and ``files`` to copy there ({name in the report's probe/ folder: source})."""
    out = Path(out)
    if not (out / RESULTS).is_file():
        return None
    results = json.loads((out / RESULTS).read_text())
    files = {name: out / name for name in (FIGURE, RESULTS, TABLE) if (out / name).is_file()}
    return dict(html=section_html(results, "probe/" + FIGURE if FIGURE in files else None), files=files)
