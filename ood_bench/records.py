"""A run's folder on disk: its metadata and its per-episode records, written so that nothing is lost.

    results/<run>/run.json        what was run (policy and its config, suite, selection, versions)
    results/<run>/records.jsonl   one JSON object per finished episode, appended and fsynced one at a time
    results/<run>/records.parquet the same records as a tidy table (rewritten when the run ends)
    results/<run>/records.csv     the same, for spreadsheets
    results/<run>/videos/         one mp4 per episode with --video

A killed run leaves at most one partial last line in records.jsonl; it is ignored (and cut off before the
next append), and the episode it belonged to runs again. An episode is recorded at most once.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

RUN_FILE = "run.json"
RECORDS_FILE = "records.jsonl"


class RunError(RuntimeError):
    """A run cannot start or continue (e.g. its folder belongs to another run); one-line message."""


def read_records(path: Path) -> list[dict]:
    """Complete records of a jsonl file; a trailing partial line (killed mid-write) is skipped."""
    if not path.exists():
        return []
    records = []
    with open(path, "rb") as f:
        lines = f.read().split(b"\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            if i == len(lines) - 1:  # the partial last line of a killed run
                continue
            raise RunError(f"{path}:{i + 1} is not a JSON record; the file was edited by hand or is corrupt")
    return records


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
            tmp = self.run_path.with_suffix(".tmp")
            tmp.write_text(json.dumps(meta, indent=1, default=str))
            os.replace(tmp, self.run_path)
        self._truncate_partial_line()
        return read_records(self.records_path)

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
