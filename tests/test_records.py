"""The run folder: append-only records that survive a kill, and refusal of another run's folder."""

import json
import os

import pandas as pd
import pytest
from recordkit import rec

from ood_bench.benchmark.records import (
    REQUIRED_COLUMNS,
    RecordsError,
    RunError,
    RunStore,
    clean_records,
    load_records,
    read_records,
)
from ood_bench.run.rollout import check_action
from ood_bench.run.runner import default_run_name

META = dict(policy="scripted", suite="single", selection={})


def test_append_and_resume(tmp_path):
    store = RunStore(tmp_path / "run")
    assert store.open(META) == []
    store.append({"episode_id": "single/pear/000", "success": True})
    assert [r["episode_id"] for r in RunStore(tmp_path / "run").open(META)] == ["single/pear/000"]


def test_partial_last_line_is_dropped_and_truncated(tmp_path):
    store = RunStore(tmp_path / "run")
    store.open(META)
    store.append({"episode_id": "a"})
    with open(store.records_path, "ab") as f:
        f.write(b'{"episode_id": "b", "succ')  # killed mid-write
    assert [r["episode_id"] for r in read_records(store.records_path)] == ["a"]
    assert [r["episode_id"] for r in store.open(META)] == ["a"]
    store.append({"episode_id": "b"})
    assert [r["episode_id"] for r in store.records()] == ["a", "b"]


def test_corrupt_middle_line_is_an_error(tmp_path):
    path = tmp_path / "records.jsonl"
    path.write_text('{"episode_id": "a"}\nnot json\n{"episode_id": "b"}\n')
    with pytest.raises(RecordsError, match="records.jsonl:2"):
        read_records(path)


def test_folder_of_another_run_is_refused(tmp_path):
    RunStore(tmp_path / "run").open(META)
    with pytest.raises(RunError, match="another run"):
        RunStore(tmp_path / "run").open(dict(META, policy="openvla"))
    assert RunStore(tmp_path / "run").open(dict(META, policy="openvla"), overwrite=True) == []
    assert json.loads((tmp_path / "run" / "run.json").read_text())["policy"] == "openvla"


def test_finalize_writes_tidy_tables_in_suite_order(tmp_path):
    store = RunStore(tmp_path / "run")
    store.open(META)
    store.append({"episode_id": "b", "success": False, "distractor_ids": ["apple"]})
    store.append({"episode_id": "a", "success": True, "distractor_ids": []})
    frame = store.finalize(order=["a", "b"])
    assert list(frame["episode_id"]) == ["a", "b"]
    assert (tmp_path / "run" / "records.parquet").exists() and (tmp_path / "run" / "records.csv").exists()


def test_check_action():
    import numpy as np

    assert check_action([0, 0, 0, 0, 0, 0, 1]).dtype == np.float64
    with pytest.raises(ValueError, match="shape"):
        check_action(np.zeros(6))
    with pytest.raises(ValueError, match="non-finite"):
        check_action([0, 0, np.nan, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="non-numeric"):
        check_action({"a": 1})


def test_run_names():
    assert default_run_name("scripted", "ood", {}) == "scripted__ood"
    assert default_run_name("remote://gpu:8765", "single", {}) == "remote-gpu-8765__single"
    assert default_run_name("scripted", "ood", {"limit": 3}) != default_run_name("scripted", "ood", {"limit": 4})


# ---------------------------------------------------------------------------------------------- every run under a root


def write_run(root, name, rows, tail="", mtime=None):
    run = root / name
    run.mkdir(parents=True, exist_ok=True)
    path = run / "records.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + tail)
    if mtime is not None:
        os.utime(path, (mtime, mtime))
    return path


def test_load_ignores_partial_trailing_line(tmp_path):
    write_run(tmp_path, "a", [rec("openvla", "single/pear/000", True), rec("openvla", "single/pear/001", False)],
              tail='{"run_id": "a", "policy": "openvla", "episode_id": "single/pe')
    df = load_records(tmp_path)
    assert list(df["episode_id"]) == ["single/pear/000", "single/pear/001"]
    assert df["success"].tolist() == [True, False]


def test_load_rejects_a_bad_line_that_is_not_the_last(tmp_path):
    write_run(tmp_path, "a", [rec("openvla", "single/pear/000", True)], tail="{not json\n")
    with pytest.raises(RecordsError, match=r"records.jsonl:2"):
        load_records(tmp_path)
    write_run(tmp_path, "a", [], tail="{broken\n" + json.dumps(rec("openvla", "single/pear/000", True)) + "\n")
    with pytest.raises(RecordsError, match=r"records.jsonl:1"):
        load_records(tmp_path)


def test_load_unreadable_files(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "records.jsonl").write_bytes(b"\xff\xfe\x00garbage\n")
    with pytest.raises(RecordsError):
        load_records(tmp_path)
    with pytest.raises(RecordsError):
        load_records(tmp_path / "no-such-root")
    (tmp_path / "a" / "records.jsonl").write_text("[1, 2]\n")
    with pytest.raises(RecordsError, match="JSON object"):
        load_records(tmp_path)


def test_load_requires_columns(tmp_path):
    row = rec("openvla", "single/pear/000", True)
    del row["grasped"]
    write_run(tmp_path, "a", [row])
    with pytest.raises(RecordsError, match="grasped"):
        load_records(tmp_path)


def test_dedup_keeps_latest_run(tmp_path):
    write_run(tmp_path, "old", [rec("openvla", "single/pear/000", False, run_id="old"),
                                rec("openvla", "single/pear/001", True, run_id="old")], mtime=1_000_000)
    write_run(tmp_path, "new", [rec("openvla", "single/pear/000", True, run_id="new"),
                                rec("octo-base", "single/pear/000", False, run_id="new")], mtime=2_000_000)
    df = load_records(tmp_path).set_index(["policy", "episode_id"]).sort_index()
    assert len(df) == 3
    assert df.loc[("openvla", "single/pear/000"), "run_id"] == "new"
    assert bool(df.loc[("openvla", "single/pear/000"), "success"]) is True
    assert df.loc[("openvla", "single/pear/001"), "run_id"] == "old"
    # make "old" the latest: its record wins
    os.utime(tmp_path / "old" / "records.jsonl", (3_000_000, 3_000_000))
    df = load_records(tmp_path).set_index(["policy", "episode_id"])
    assert df.loc[("openvla", "single/pear/000"), "run_id"] == "old"


def test_dedup_within_a_run_keeps_last_line(tmp_path):
    write_run(tmp_path, "a", [rec("openvla", "single/pear/000", False, error="killed"),
                              rec("openvla", "single/pear/000", True)])
    df = load_records(tmp_path)
    assert len(df) == 1 and df["success"].item() and df["error"].item() == ""


def test_parquet_only_where_no_jsonl(tmp_path):
    write_run(tmp_path, "a", [rec("openvla", "single/pear/000", True, run_id="a")])
    pd.DataFrame([rec("openvla", "single/pear/000", False, run_id="a")]).to_parquet(tmp_path / "a" / "records.parquet")
    (tmp_path / "b").mkdir()
    pd.DataFrame([rec("octo-base", "single/pear/000", True, run_id="b")]).to_parquet(tmp_path / "b" / "records.parquet")
    (tmp_path / "paper").mkdir()  # a directory without records, like results/paper
    df = load_records(tmp_path).set_index("policy")
    assert bool(df.loc["openvla", "success"]) is True  # the jsonl, not the parquet
    assert bool(df.loc["octo-base", "success"]) is True


def test_empty_root(tmp_path):
    df = load_records(tmp_path)
    assert df.empty and set(REQUIRED_COLUMNS) <= set(df.columns)


def test_clean_rejects_non_boolean():
    df = pd.DataFrame([rec("openvla", "single/pear/000", True)])
    df["success"] = ["yes"]
    with pytest.raises(RecordsError, match="success"):
        clean_records(df)
