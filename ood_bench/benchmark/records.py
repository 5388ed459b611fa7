"""A run's folder on disk: its metadata and its per-episode records, written so that nothing is lost.

    results/<run>/run.json        what was run (policy and its config, suite, selection, versions)
    results/<run>/records.jsonl   one JSON object per finished episode, appended and fsynced one at a time
    results/<run>/records.parquet the same records as a tidy table (rewritten when the run ends)
    results/<run>/records.csv     the same, for spreadsheets
    results/<run>/frames/         each episode's first overhead frame, a small JPEG written as it starts
    results/<run>/videos/         one H.264 mp4 per episode with --video

A killed run leaves at most one partial last line in records.jsonl; it is ignored (and cut off before the
next append), and the episode it belonged to runs again. An episode is recorded at most once.

Records are read only here: ``read_records`` for one run's file, ``load_records`` for every run under a
results root (what ``ood-bench table`` shows).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pandas as pd

from .errors import OodBenchError

RUN_FILE = "run.json"
RECORDS_FILE = "records.jsonl"
REQUIRED_COLUMNS = ("run_id", "policy", "suite", "episode_id", "target", "success", "grasped", "consecutive_grasp")
BOOL_COLUMNS = ("success", "grasped", "consecutive_grasp")
STR_COLUMNS = ("run_id", "policy", "suite", "episode_id", "target", "error")
# the policy's display name and, for a served policy, its remote://HOST:PORT; "" where a record has none
OPTIONAL_STR_COLUMNS = ("policy_display_name", "policy_address")
DEDUP_KEY = ["policy", "episode_id"]
# a record's obs_mode: what the env rendered for its episode
IMAGE_OBS_MODE = "rgb+segmentation"  # the overhead camera rendered and green-screened at every step
STATE_OBS_MODE = "state_dict"  # physics only: nothing rendered (``env.render_rgb_array()`` renders on demand)
OBS_MODE_LABELS = {IMAGE_OBS_MODE: "the camera rendered at every step",
                   STATE_OBS_MODE: "physics only (the first frame rendered once)"}
FRAMES_DIR = "frames"
VIDEOS_DIR = "videos"


class RunError(OodBenchError):
    """A run cannot start or continue (e.g. its folder belongs to another run); one-line message."""


class RecordsError(OodBenchError):
    """Records that cannot be read or do not have the expected shape."""


def read_records(path: Path) -> list[dict]:
    """Complete records of a jsonl file; a trailing partial line (killed mid-write) is skipped.

    Any other line that is not a JSON object raises ``RecordsError`` naming the file and line.
    """
    path = Path(path)
    if not path.exists():
        return []
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise RecordsError(f"cannot read {path}: {e}") from e
    lines = text.split("\n")  # the last item is "" when the file ends with a newline
    records = []
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as e:
            if i == len(lines) - 1:  # the partial last line of a killed run
                break
            raise RecordsError(f"{path}:{i + 1}: not valid JSON ({e.msg}); the file was edited by hand or is corrupt") from e
        if not isinstance(record, dict):
            raise RecordsError(f"{path}:{i + 1}: a record must be a JSON object")
        records.append(record)
    return records


def episode_stem(episode_id: str) -> str:
    """An episode's file name stem in a run folder: ``single/pear/004`` -> ``single__pear__004``."""
    return episode_id.replace("/", "__")


def frame_path(folder: Path, episode_id: str) -> Path:
    """The first overhead frame of an episode of the run in ``folder`` (JPEG)."""
    return Path(folder) / FRAMES_DIR / f"{episode_stem(episode_id)}.jpg"


def video_path(folder: Path, episode_id: str) -> Path:
    """The video of an episode of the run in ``folder`` (H.264 mp4, written with ``--video``)."""
    return Path(folder) / VIDEOS_DIR / f"{episode_stem(episode_id)}.mp4"


class RunStore:
    """Append-only record store of one run folder."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.records_path = self.folder / RECORDS_FILE
        self.run_path = self.folder / RUN_FILE

    # ---- metadata
    def read_meta(self) -> dict | None:
        if not self.run_path.exists():
            return None
        try:
            return json.loads(self.run_path.read_text())
        except json.JSONDecodeError:
            raise RunError(f"{self.run_path} is not valid JSON") from None

    def open(self, meta: dict, identity_keys=("policy", "suite", "selection"), overwrite: bool = False) -> list[dict]:
        """Start or resume the run; returns the records already there. Refuses a folder of another run."""
        if overwrite and self.folder.exists():
            for name in (RECORDS_FILE, RUN_FILE, "records.parquet", "records.csv"):
                (self.folder / name).unlink(missing_ok=True)
            for name in (FRAMES_DIR, VIDEOS_DIR):
                shutil.rmtree(self.folder / name, ignore_errors=True)
        existing = self.read_meta()
        if existing is not None:
            for key in identity_keys:
                if existing.get(key) != meta.get(key):
                    raise RunError(f"{self.folder} holds another run ({key}: {existing.get(key)!r}, not {meta.get(key)!r}); "
                                   f"use another --run-name or --overwrite")
        elif self.records_path.exists():
            raise RunError(f"{self.folder} has records but no {RUN_FILE}; use another --run-name or --overwrite")
        self.folder.mkdir(parents=True, exist_ok=True)
        if existing is None:
            self._write_meta(meta)
        self._truncate_partial_line()
        return read_records(self.records_path)

    def add_session(self, session: dict) -> None:
        """Append one invocation of the run (started, wall seconds, episodes run, workers) to run.json's
        ``sessions``: a resumed run has several, and its wall time is their sum."""
        meta = self.read_meta() or {}
        meta["sessions"] = [*meta.get("sessions", []), session]
        self._write_meta(meta)

    def _write_meta(self, meta: dict) -> None:
        tmp = self.run_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(meta, indent=1, default=str))
        os.replace(tmp, self.run_path)

    def _truncate_partial_line(self):
        if not self.records_path.exists():
            return
        data = self.records_path.read_bytes()
        if data and not data.endswith(b"\n"):
            keep = data.rfind(b"\n") + 1
            with open(self.records_path, "r+b") as f:
                f.truncate(keep)

    # ---- records
    def append(self, record: dict) -> None:
        line = (json.dumps(record, default=str, allow_nan=True) + "\n").encode()
        fd = os.open(self.records_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, line)  # one write of one line: a crash leaves at most a partial last line
            os.fsync(fd)
        finally:
            os.close(fd)

    def records(self) -> list[dict]:
        return read_records(self.records_path)

    def finalize(self, order: list[str] | None = None) -> pd.DataFrame:
        """Write the tidy table (Parquet and CSV) in suite order; returns it."""
        frame = records_frame(self.records(), order)
        if len(frame):
            flat = frame.copy()
            for column in flat.columns:  # nested values (lists, dicts) as JSON text in the table files
                if flat[column].map(lambda v: isinstance(v, (list, dict))).any():
                    flat[column] = flat[column].map(lambda v: json.dumps(v) if isinstance(v, (list, dict)) else v)
            flat.to_parquet(self.folder / "records.parquet", index=False)
            flat.to_csv(self.folder / "records.csv", index=False)
        return frame


def records_frame(records: list[dict], order: list[str] | None = None) -> pd.DataFrame:
    frame = pd.DataFrame(records)
    if order and len(frame):
        rank = {eid: i for i, eid in enumerate(order)}
        frame = frame.assign(_rank=frame["episode_id"].map(lambda e: rank.get(e, len(rank)))).sort_values("_rank")
        frame = frame.drop(columns="_rank").reset_index(drop=True)
    return frame


# ---------------------------------------------------------------------------------------------- every run


def load_records(root: Path) -> pd.DataFrame:
    """Every episode record under ``root``, one row per (policy, episode_id).

    Reads ``root/<run>/records.jsonl`` for every run directory (``records.parquet`` only where a run has no
    jsonl: the jsonl is the source of truth). Directories without records (e.g. ``results/paper``) are skipped.

    De-duplication: runs are ordered by the modification time of their records file (ties by directory
    name), lines within a run by position, and for each (policy, episode_id) the last record in that order
    is kept: the latest run wins, and within a run the latest line. The kept record may be an errored one.
    """
    root = Path(root)
    if not root.is_dir():
        raise RecordsError(f"results root {root} is not a directory")
    runs = []
    for run_dir in root.iterdir():
        if not run_dir.is_dir():
            continue
        jsonl, parquet = run_dir / RECORDS_FILE, run_dir / "records.parquet"
        source = jsonl if jsonl.is_file() else parquet if parquet.is_file() else None
        if source is not None:
            runs.append((source.stat().st_mtime_ns, run_dir.name, source))
    frames = []
    for _, name, source in sorted(runs):
        frame = pd.DataFrame(read_records(source)) if source.suffix == ".jsonl" else _read_parquet(source)
        if frame.empty:
            continue
        frame["run_id"] = frame["run_id"].fillna(name) if "run_id" in frame else name
        missing = [c for c in REQUIRED_COLUMNS if c not in frame]
        if missing:
            raise RecordsError(f"{source}: records lack column(s) {', '.join(missing)}")
        frames.append(frame)
    if not frames:
        return pd.DataFrame({c: pd.Series(dtype=bool if c in BOOL_COLUMNS else object) for c in REQUIRED_COLUMNS})
    return clean_records(pd.concat(frames, ignore_index=True))


def clean_records(records: pd.DataFrame) -> pd.DataFrame:
    """Checks the columns, normalises their types (``error`` and the optional text columns default to ``""``)
    and de-duplicates on
    (policy, episode_id) keeping the last row. Idempotent."""
    missing = [c for c in REQUIRED_COLUMNS if c not in records]
    if missing:
        raise RecordsError(f"records lack column(s) {', '.join(missing)}")
    df = records.copy()
    for col in ("error", *OPTIONAL_STR_COLUMNS):
        if col not in df:
            df[col] = ""
    for col in (*STR_COLUMNS, *OPTIONAL_STR_COLUMNS):
        df[col] = df[col].where(df[col].notna(), "").astype(str)
    df["error"] = df["error"].str.strip()
    for col in BOOL_COLUMNS:
        df[col] = _as_bool(df[col], col)
    return df.drop_duplicates(DEDUP_KEY, keep="last").reset_index(drop=True)


def recorded_display_names(records: pd.DataFrame | None) -> dict[str, str]:
    """Each policy's display name as its latest record states it (the served policy's, for ``remote://``)."""
    if records is None or "policy_display_name" not in records:
        return {}
    named = records[records["policy_display_name"].notna() & (records["policy_display_name"] != "")]
    return dict(zip(named["policy"], named["policy_display_name"].astype(str)))  # later rows win


def _read_parquet(path: Path) -> pd.DataFrame:
    try:
        return pd.read_parquet(path)
    except Exception as e:  # pyarrow raises several unrelated types for a bad file
        raise RecordsError(f"cannot read {path}: {e}") from e


def _as_bool(series: pd.Series, name: str) -> pd.Series:
    if series.dtype == bool:
        return series

    def convert(value):
        if value is None or (not isinstance(value, str) and pd.isna(value)):
            return False  # e.g. an errored episode that never measured it
        if isinstance(value, (bool, int, float)) and value in (0, 1):
            return bool(value)
        if hasattr(value, "item") and value.item() in (0, 1):  # numpy scalars
            return bool(value.item())
        raise RecordsError(f"column {name!r}: {value!r} is not a boolean")

    return series.map(convert).astype(bool)
