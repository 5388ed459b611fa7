"""The run folder: append-only records that survive a kill, and refusal of another run's folder."""

import json

import pytest

from ood_bench.records import RunError, RunStore, read_records
from ood_bench.runner import check_action, default_run_name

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
    with pytest.raises(RunError, match="records.jsonl:2"):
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
