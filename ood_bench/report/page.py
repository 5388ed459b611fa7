"""``ood-bench report``: the results as one static HTML page, its figures and the episodes' media.

    <out>/index.html          the page: figures, Tables I-III, the episode browser, the runs (CSS and JS inline)
    <out>/figures/*.png|svg   the bar charts
    <out>/media/<run>/...     each episode's first frame (and video), linked from the run folders

The page loads nothing from the network and needs no server: open ``index.html`` from disk. Its folder can
be moved or archived as a whole (the media are hard links, or copies across file systems).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass, field
from datetime import datetime
from importlib import metadata, resources
from pathlib import Path
from urllib.parse import quote

import yaml

from ..benchmark import suites
from ..benchmark.errors import UsageError
from ..benchmark.protocol import Protocol, ProtocolError
from ..benchmark.records import OBS_MODE_LABELS
from ..results import GRASP_METRICS, Reference, build_tables
from ..results.paper import CITATION
from . import figures, probe
from .runs import OUTCOMES, ReportData, Run, collect

GENERATOR = "ood-bench report"
INDEX = "index.html"
OWNED = ("figures", "media", "probe")  # folders of <out> that a new report replaces


@dataclass
class Report:
    index: Path
    figures: list[figures.FigureFiles]
    episodes: int
    runs: int
    seconds: float = 0.0
    missing_frames: list[str] = field(default_factory=list)


def build_report(results_root: Path, out: Path, policies: list[str] | None = None, compare_paper: bool = False,
                 grasp_metric: str = "grasped", probes=()) -> Report:
    """Write the report of every record under ``results_root`` (of ``policies``) to ``out``, with the depth probe's
    results of ``probes`` and of the probe folders under ``results_root``."""
    started = time.perf_counter()
    data = collect(Path(results_root), policies, grasp_metric)
    out = Path(out)
    try:
        return _write(data, out, Path(results_root), compare_paper, grasp_metric, started,
                      probe.probe_folders(Path(results_root), probes))
    except OSError as err:  # a folder that cannot be written: bad input, not a bug
        raise UsageError(f"cannot write the report to {out}: {err.strerror or err}") from err


def _write(data: ReportData, out: Path, results_root: Path, compare_paper: bool, grasp_metric: str,
           started: float, probe_folders: list[Path]) -> Report:
    _prepare(out, results_root)
    ref = Reference.load(data.records)
    tables = build_tables(data.records, ("II", "III", "I"), grasp_metric, ref=ref)
    by_key = {t.key: t for t in tables}
    names = {p: ref.name(p) for p in data.policies}
    colours = figures.policy_colours(data.policies)
    charts = [figures.ood_chart(by_key["II"]), figures.partial_chart(by_key["III"]),
              figures.indomain_ood_chart(by_key["I"], by_key["II"])]
    charts = [c for c in charts if any(cell.value is not None for g in c.groups for cell in g.cells.values())]
    drawn = figures.write_figures(charts, out / "figures", data.policies, names, colours, compare_paper)
    episodes = _link_media(data, out)
    html = _environment().get_template("report.html.j2").render(
        generator=GENERATOR, version=_version(), generated=datetime.now().astimezone().isoformat(timespec="minutes"),
        policies=data.policies, policy_names=[names[p] for p in data.policies], names=names, colours=colours,
        policy_index={p: i for i, p in enumerate(data.policies)}, compare_paper=compare_paper, citation=CITATION,
        n_episodes=len(episodes), runs=[_run_view(r) for r in data.runs], tables=tables,
        figures=[dict(stem=f.stem, title=f.title, caption=f.caption, png=_url(f.png, out), svg=_url(f.svg, out))
                 for f in drawn],
        episodes=episodes, filters=_filters(data, names), outcomes=OUTCOMES,
        outcome_counts={k: sum(e["outcome"] == k for e in episodes) for k in OUTCOMES},
        grasp_note=f"grasp only: {GRASP_METRICS[grasp_metric]}, not lifted",
        has_video=any(e["video"] for e in episodes),
        episode_data=dict(episodes=[{k: e[k] for k in ("record", "run", "outcome", "frame", "video")}
                                    for e in episodes], outcomes=OUTCOMES, names=names),
        probes=probe.sections(probe_folders, out), css=_asset("report.css"), js=_asset("report.js"),
    )
    index = out / INDEX
    tmp = index.with_name(INDEX + ".tmp")
    tmp.write_text(html, encoding="utf-8")
    os.replace(tmp, index)
    missing = [e["record"]["episode_id"] for e in episodes if not e["frame"]]
    return Report(index, drawn, len(episodes), len(data.runs), time.perf_counter() - started, missing)


def _prepare(out: Path, results_root: Path) -> None:
    """Make ``out`` ready for a new report; refuse a folder that holds anything else."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file; give a folder for the report")
    if out.resolve() == results_root.resolve():
        raise UsageError(f"--out {out} is the results folder; give a folder of its own for the report")
    if out.is_dir() and any(out.iterdir()):
        index = out / INDEX
        if not (index.is_file() and f'content="{GENERATOR}"' in index.read_text(errors="replace")[:2000]):
            raise UsageError(f"--out {out} is not empty and holds no ood-bench report; choose another folder")
        for name in OWNED:
            shutil.rmtree(out / name, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)


def _link_media(data: ReportData, out: Path) -> list[dict]:
    """The episodes with their frame and video linked under ``out/media`` (paths relative to ``out``)."""
    episodes = []
    for e in data.episodes:
        e = dict(e)
        for kind in ("frame", "video"):
            if e[kind] is not None:
                target = out / "media" / e["run"] / e[kind].parent.name / e[kind].name
                _link(e[kind], target)
                e[kind] = _url(target, out)
        record = e["record"]
        e["filter"] = dict(policy=record["policy"], suite=record["suite"], target=record["target"],
                           texture=record.get("robot_texture") or "", outcome=e["outcome"])
        episodes.append(e)
    return episodes


def _link(source: Path, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(source, target)
    except OSError:  # another file system, or links not allowed: a copy
        shutil.copy2(source, target)


def _filters(data: ReportData, names: dict[str, str]) -> list[dict]:
    """The episode browser's filters, each with the values present, in the benchmark's order."""
    records = data.records

    def present(column: str, order: list[str]) -> list[str]:
        values = set(records[column].astype(str)) if column in records else set()
        return [v for v in order if v in values] + sorted(values - set(order))

    suite_names = [s.name for s in suites.definitions()]
    filters = [
        dict(name="suite", label="suite", options=[(v, v) for v in present("suite", suite_names)]),
        dict(name="target", label="target", options=[(v, v.replace("_", " ")) for v in present("target", suites.targets())]),
        dict(name="texture", label="robot texture",
             options=[(v, v) for v in present("robot_texture", suites.robot_textures())]),
        dict(name="outcome", label="outcome", options=list(OUTCOMES.items())),
    ]
    if len(data.policies) > 1:
        filters.insert(0, dict(name="policy", label="policy", options=[(p, names[p]) for p in data.policies]))
    return filters


def _run_view(run: Run) -> dict:
    meta, first = run.meta, (run.records.iloc[0].to_dict() if len(run.records) else {})
    config = meta.get("policy_config") or first.get("policy_config") or {}
    versions = meta.get("versions") or first.get("versions") or {}
    sessions = meta.get("sessions") or []
    n = len(run.records)
    facts = [("policy", meta.get("policy") or first.get("policy", ""))]
    address = meta.get("policy_address") or first.get("policy_address")
    if address:  # a served policy's run: recorded as that policy, the address beside it
        facts.append(("served from", str(address)))
    facts.append(("suite", meta.get("suite", "—")))
    if meta.get("selection"):
        facts.append(("selection", json.dumps(meta["selection"])))
    facts.append(("checkpoint", str(config.get("checkpoint") or "none")))
    facts.append(("created", meta.get("created", "—")))
    if run.wall_seconds is not None:
        workers = sorted({s.get("workers") or 1 for s in sessions})
        executors = sorted({s["executor"] for s in sessions if s.get("executor", "process") != "process"})
        facts.append(("wall time", f"{run.wall_seconds:.0f} s in {len(sessions)} session"
                                   f"{'' if len(sessions) == 1 else 's'} ({'/'.join(map(str, workers))} worker"
                                   f"{'' if workers == [1] else 's'}{''.join(f', {e}' for e in executors)})"))
    else:
        facts.append(("wall time", "not recorded (the run is going on, was killed, or predates session records)"))
    facts.append(("episode time", f"{run.episode_seconds:.0f} s in all, {run.episode_seconds / max(n, 1):.1f} s "
                                  f"per episode"))
    facts.append(("protocol", _protocol_label(meta, first)))
    facts.append(("render backend", "; ".join(run.render_backends) or "—"))
    if run.obs_modes:
        facts.append(("rendering", "; ".join(OBS_MODE_LABELS.get(m, m) for m in run.obs_modes)))
    return dict(id=run.id, policy=meta.get("policy") or first.get("policy"), recorded=n,
                planned=len(meta.get("episodes") or []), errors=run.errors, facts=facts, versions=versions,
                config=yaml.safe_dump(config, sort_keys=False, allow_unicode=True).strip() or "{}")


def _protocol_label(meta: dict, first: dict) -> str:
    """The protocol the run's episodes ran under (physics and control frequency, steps), as run.json states it,
    else as its records do; a run from before protocols were recorded says so."""
    stated = meta.get("protocol")
    in_record = dict(sim_freq=first.get("sim_freq"), control_freq=first.get("control_freq"),
                     max_episode_steps=first.get("max_steps"))
    if stated is None and all(isinstance(v, (int, float)) and v == v for v in in_record.values()):  # no NaN
        stated = {k: int(v) for k, v in in_record.items()}
    if stated is None:
        return "not recorded (the run predates protocols in run.json)"
    try:
        return Protocol.from_mapping(stated, source=f"run {meta.get('run_id', '')} protocol").label()
    except ProtocolError:
        return json.dumps(stated)


def _environment():
    import jinja2
    from markupsafe import Markup, escape

    def code(text: str) -> Markup:
        """Escapes the text; `backticked` spans become <code>."""
        parts = str(text).split("`")
        return Markup("".join(f"<code>{escape(p)}</code>" if i % 2 else str(escape(p)) for i, p in enumerate(parts)))

    env = jinja2.Environment(loader=jinja2.PackageLoader("ood_bench.report", "templates"),
                             autoescape=True, trim_blocks=True, lstrip_blocks=True,
                             undefined=jinja2.StrictUndefined)
    env.filters["code"] = code
    env.policies["json.dumps_kwargs"] = {"sort_keys": False}  # a record's fields in the order the runner wrote them
    return env


def _asset(name: str) -> str:
    return resources.files("ood_bench.report").joinpath("templates", name).read_text(encoding="utf-8")


def _url(path: Path, base: Path) -> str:
    return quote(path.relative_to(base).as_posix())


def _version() -> str:
    try:
        return metadata.version("ood-bench")
    except metadata.PackageNotFoundError:
        return "(not installed)"
