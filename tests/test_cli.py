"""Bad input gives one line on stderr and exit status 2, never a traceback, and never loses records."""

import json
import shutil

import pytest
from cliutil import one_line_error, ood_bench

from ood_bench.policies.registry import policy_dir


def test_unknown_policy():
    assert "unknown policy 'nope'" in one_line_error(ood_bench("run", "--policy", "nope"))


def test_unknown_suite():
    assert "unknown suite 'nope'" in one_line_error(ood_bench("run", "--suite", "nope"))


def test_unknown_episode():
    assert "single/pear/999" in one_line_error(ood_bench("run", "--episodes", "single/pear/999"))


def test_empty_selection_and_bad_workers():
    assert "no episodes" in one_line_error(ood_bench("run", "--suite", "single", "--target", "coke_can"))
    assert "invalid choice" in one_line_error(ood_bench("run", "--target", "banana"))
    assert "--workers" in one_line_error(ood_bench("run", "--workers", "0"))


def test_bad_policy_setting():
    assert "has no setting" in one_line_error(ood_bench("run", "--set", "not_a_setting=1", "--limit", "1"))


def test_missing_asset_names_the_fix(tmp_path):
    proc = ood_bench("run", "--episodes", "single/pear/000", "--results-dir", tmp_path / "results",
                     env={"OOD_BENCH_CACHE": str(tmp_path / "empty-cache")})
    assert "ood-bench assets fetch" in one_line_error(proc)


def test_results_folder_of_another_run_is_refused_and_kept(tmp_path):
    run = tmp_path / "results" / "mine"
    run.mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"policy": "openvla", "suite": "single", "selection": {}}))
    (run / "records.jsonl").write_text('{"episode_id": "single/pear/000", "success": true}\n')
    proc = ood_bench("run", "--suite", "single", "--run-name", "mine", "--results-dir", tmp_path / "results")
    assert "another run" in one_line_error(proc)
    assert (run / "records.jsonl").read_text() == '{"episode_id": "single/pear/000", "success": true}\n'


def test_table_without_records(tmp_path):
    assert "no records" in one_line_error(ood_bench("table", "--results-dir", tmp_path))


def test_preview_unknown_episode():
    assert "unknown episode" in one_line_error(ood_bench("preview", "nope/000"))


def test_list_shows_suites_policies_and_envs():
    proc = ood_bench("list")
    assert proc.returncode == 0, proc.stderr
    for text in ("distractor", "216 episodes", "revla-ds-gradual", "OodBench-PickCokeCanHorizontal-v0"):
        assert text in proc.stdout


def test_a_listing_cut_short_by_its_reader_ends_quietly():
    import os
    import subprocess
    import sys

    from cliutil import TESTS

    env = {**os.environ, "PYTHONPATH": f"{TESTS}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    cli = subprocess.Popen([sys.executable, "-m", "ood_bench.cli", "list", "episodes", "--suite", "all"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    cli.stdout.readline()
    cli.stdout.close()  # as `| head -1` does
    _, stderr = cli.communicate(timeout=120)
    assert cli.returncode == 0 and stderr == b"", stderr.decode()


@pytest.fixture
def faulty_policy_dir(tmp_path):
    folder = tmp_path / "policies"
    folder.mkdir()
    shutil.copy(policy_dir() / "scripted.yaml", folder / "scripted.yaml")
    for name, cls in (("raises", "RaisingPolicy"), ("nan", "NaNPolicy"), ("wrong-shape", "WrongShapePolicy")):
        (folder / f"{name}.yaml").write_text(
            f"name: {name}\ndisplay_name: {name}\nadapter: 'faulty_policies:{cls}'\ncheckpoint: null\n")
    return folder


@pytest.mark.slow
def test_failing_policies_fail_their_episode_and_the_run_goes_on(tmp_path, faulty_policy_dir):
    env = {"OOD_BENCH_POLICY_DIR": str(faulty_policy_dir)}
    reasons = {"raises": "model exploded", "nan": "non-finite", "wrong-shape": "shape (6,)"}
    for name, reason in reasons.items():
        proc = ood_bench("run", "--policy", name, "--episodes", "single/pear/000", "single/pear/001",
                         "--results-dir", tmp_path / "results", "--quiet", env=env)
        assert proc.returncode == 0, proc.stderr
        folder = next((tmp_path / "results").glob(f"{name}__*"))
        records = [json.loads(line) for line in (folder / "records.jsonl").read_text().splitlines()]
        assert [r["episode_id"] for r in records] == ["single/pear/000", "single/pear/001"]
        for r in records:
            assert reason in r["error"] and r["error"].startswith("policy:")
            assert r["success"] is False and r["steps"] == 2


def test_corrupt_asset_names_the_fix(tmp_path):
    import shutil

    from ood_bench.benchmark import paths

    cache = tmp_path / "cache"
    shutil.copytree(paths.cache_dir(), cache)
    overlay = cache / "raw" / "simpler-env/ManiSkill2_real2sim/data/real_inpainting/google_coke_can_real_eval_1.png"
    overlay.write_bytes(b"not a png")
    proc = ood_bench("run", "--episodes", "single/pear/000", "--results-dir", tmp_path / "results",
                     env={"OOD_BENCH_CACHE": str(cache)})
    line = one_line_error(proc)
    assert "corrupt" in line and "ood-bench assets fetch" in line
