"""What a report shows, read from the run folders: the records, each episode's outcome and media, each run.

Records are read by ``ood_bench.benchmark.records.load_records`` (one per policy and episode, the latest run's), and
each is found in its run folder by its ``run_id`` (the folder name, or the ``run_id`` in its run.json).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ..benchmark.errors import UsageError
from ..benchmark.records import RunStore, frame_path, load_records, video_path
from ..results import GRASP_METRICS, Reference

# an episode's outcome, as the episode browser frames it: key -> label, in the order of its filter
OUTCOMES = {"success": "success", "grasp": "grasp only", "failure": "failure", "error": "error"}
PER_RUN_FIELDS = ("policy_config", "versions")  # shown once per run, not with every episode


def outcome(record: dict, grasp_metric: str = "grasped") -> str:
    """``error`` (the episode ended with one), ``success``, ``grasp`` (grasped, not lifted) or ``failure``."""
    if record.get("error"):
        return "error"
    if record.get("success"):
        return "success"
    return "grasp" if record.get(grasp_metric) else "failure"


@dataclass
class Run:
    """One run folder with records in the report."""

    folder: Path
    meta: dict
    records: pd.DataFrame

    @property
    def id(self) -> str:
        return self.folder.name

    @property
    def wall_seconds(self) -> float | None:
        """Sum of the run's sessions (each ``ood-bench run`` invocation); None for a run that kept none."""
        sessions = self.meta.get("sessions") or []
        return sum(float(s.get("seconds", 0)) for s in sessions) if sessions else None

    @property
    def episode_seconds(self) -> float:
        """Sum of the episodes' own times (simulation and policy)."""
        if "seconds" not in self.records:
            return 0.0
        return float(pd.to_numeric(self.records["seconds"], errors="coerce").fillna(0).sum())

    @property
    def render_backends(self) -> list[str]:
        if "render_backend" not in self.records:
            return []
        return sorted({str(b) for b in self.records["render_backend"].dropna()})

    @property
    def obs_modes(self) -> list[str]:
        """What the env observed in the run's episodes (``records.IMAGE_OBS_MODE`` or ``STATE_OBS_MODE``)."""
        if "obs_mode" not in self.records:
            return []
        return sorted({str(m) for m in self.records["obs_mode"].dropna()})

    @property
    def errors(self) -> list[dict]:
        failed = self.records[self.records["error"] != ""]
        return [dict(episode_id=r["episode_id"], error=r["error"], traceback=_text(r.get("traceback")))
                for _, r in failed.iterrows()]


@dataclass
class ReportData:
    records: pd.DataFrame  # cleaned, one row per (policy, episode)
    runs: list[Run]
    policies: list[str]  # in the tables' order
    episodes: list[dict] = field(default_factory=list)  # one per record, for the episode browser


def collect(results_root: Path, policies: list[str] | None = None, grasp_metric: str = "grasped") -> ReportData:
    """Every record under ``results_root`` (of ``policies`` when given) with its run and media."""
    if grasp_metric not in GRASP_METRICS:
        raise UsageError(f"grasp metric must be one of {', '.join(GRASP_METRICS)}, got {grasp_metric!r}")
    records = load_records(Path(results_root))
    if records.empty:
        raise UsageError(f"no records under {results_root}; run `ood-bench run` first")
    if policies:
        unknown = sorted(set(policies) - set(records["policy"]))
        if unknown:
            raise UsageError(f"no records of policy {', '.join(unknown)} under {results_root}; "
                             f"recorded: {', '.join(sorted(set(records['policy'])))}")
        records = records[records["policy"].isin(policies)].reset_index(drop=True)
    folders = _run_folders(Path(results_root))
    order = Reference.load().order(records["policy"])
    rank = {p: i for i, p in enumerate(order)}
    records = records.assign(_rank=records["policy"].map(rank)).sort_values("_rank", kind="stable")
    records = records.drop(columns="_rank").reset_index(drop=True)
    runs = {}
    for run_id, group in records.groupby("run_id", sort=False):
        folder = folders.get(run_id, Path(results_root) / run_id)
        runs[run_id] = Run(folder, (RunStore(folder).read_meta() or {}) if folder.is_dir() else {},
                           group.reset_index(drop=True))
    episodes = [_episode(row, runs[row["run_id"]], grasp_metric)
                for row in json.loads(records.to_json(orient="records", default_handler=str))]
    return ReportData(records, list(runs.values()), order, episodes)


def _run_folders(root: Path) -> dict[str, Path]:
    """run_id -> folder, for every folder under ``root`` with a run.json (by folder name and by its run_id)."""
    out = {}
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        out.setdefault(folder.name, folder)
        meta = RunStore(folder).read_meta()  # a run.json that is not JSON: RunError, one line
        if meta and meta.get("run_id"):
            out.setdefault(str(meta["run_id"]), folder)
    return out


def _episode(record: dict, run: Run, grasp_metric: str) -> dict:
    frame, video = frame_path(run.folder, record["episode_id"]), video_path(run.folder, record["episode_id"])
    return dict(
        record={k: v for k, v in record.items() if k not in PER_RUN_FIELDS},
        run=run.id,
        outcome=outcome(record, grasp_metric),
        frame=frame if frame.is_file() else None,
        video=video if video.is_file() else None,
    )


def _text(value) -> str:
    return "" if value is None or (isinstance(value, float) and pd.isna(value)) else str(value)
