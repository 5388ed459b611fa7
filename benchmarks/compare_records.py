"""Compare two runs' records field by field, ignoring only wall-clock fields; exit 1 on any difference.

    .venv/bin/python benchmarks/compare_records.py RUN_FOLDER_BEFORE RUN_FOLDER_AFTER

Each folder is a run's folder (its ``records.jsonl``). Records are matched by ``episode_id``; every field must be
equal (floats exactly), except the wall-clock ones (``TIMING_FIELDS``): a speed-up must leave every outcome,
label and count of a record as it was. Prints one line per difference and a summary.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

TIMING_FIELDS = frozenset({"seconds", "finished_at"})


def load_records(folder: Path) -> dict[str, dict]:
    lines = (folder / "records.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines if line.strip()]
    return {r["episode_id"]: r for r in records}


def differences(before: dict, after: dict, ignore=TIMING_FIELDS) -> list[str]:
    """``episode_id: field: before != after`` for every field that differs (a missing field or record counts)."""
    out = [f"{eid}: only in the first run" for eid in sorted(before.keys() - after.keys())]
    out += [f"{eid}: only in the second run" for eid in sorted(after.keys() - before.keys())]
    for eid in sorted(before.keys() & after.keys()):
        a, b = before[eid], after[eid]
        for key in sorted((a.keys() | b.keys()) - ignore):
            if a.get(key, "<missing>") != b.get(key, "<missing>"):
                out.append(f"{eid}: {key}: {a.get(key, '<missing>')!r} != {b.get(key, '<missing>')!r}")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    args = parser.parse_args(argv)
    before, after = load_records(args.before), load_records(args.after)
    diffs = differences(before, after)
    for line in diffs:
        print(line)
    same = len(before.keys() & after.keys())
    print(f"{same} episodes in both, {len(diffs)} differences (ignoring {', '.join(sorted(TIMING_FIELDS))})")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
