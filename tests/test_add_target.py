"""Adding a target takes YAML alone: in a copy of the package, a new catalogue object and OOD target show up
in `ood-bench list`, in the Table II columns and in `preview`, with no code change."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ood_bench import paths

FAKE = "fake_soup"


@pytest.fixture(scope="module")
def checkout(tmp_path_factory):
    """A copy of the package and its data folders, with the fake target added to the YAML."""
    root = tmp_path_factory.mktemp("checkout")
    package = Path(__file__).resolve().parents[1] / "ood_bench"
    shutil.copytree(package, root / "ood_bench", ignore=shutil.ignore_patterns("__pycache__", "data"))
    for folder in paths.DATA_FOLDERS:
        shutil.copytree(paths.data_file(folder), root / folder)
    objects_yaml, suites_yaml = root / "scenes" / "objects.yaml", root / "scenes" / "suites.yaml"
    objects = yaml.safe_load(objects_yaml.read_text())
    objects["objects"][FAKE] = dict(source="ycb", model="tomato_soup_can", prompt="fake soup", kind="can")
    objects_yaml.write_text(yaml.safe_dump(objects, sort_keys=False))
    suites = yaml.safe_load(suites_yaml.read_text())
    suites["ood_targets"][FAKE] = dict(quat=[1.0, 0.0, 0.0, 0.0], label="fake")
    suites["suites"]["single"]["targets"].append(FAKE)
    suites_yaml.write_text(yaml.safe_dump(suites, sort_keys=False))
    return root


def ood_bench(checkout, cwd, *args):
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    env.pop("OOD_BENCH_RESULTS", None)
    proc = subprocess.run([sys.executable, "-m", "ood_bench.cli", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_new_target_is_listed(checkout, tmp_path):
    listing = ood_bench(checkout, tmp_path, "list", "suites")
    assert f"single        144 episodes  pear, mustard_bottle, tomato_soup_can, {FAKE}" in listing
    episodes = ood_bench(checkout, tmp_path, "list", "episodes", "--suite", "single", "--target", FAKE).splitlines()
    assert len(episodes) == 36 and all(line.startswith(f"single/{FAKE}/") and "pick fake soup" in line
                                       for line in episodes)


def test_new_target_is_a_table_ii_column(checkout, tmp_path):
    run = tmp_path / "results" / "some-run"
    run.mkdir(parents=True)
    record = dict(run_id="some-run", policy="scripted", setting="single", episode_id=f"single/{FAKE}/000",
                  target=FAKE, success=True, grasped=True, consecutive_grasp=True, error="")
    (run / "records.jsonl").write_text(json.dumps(record) + "\n")
    table = ood_bench(checkout, tmp_path, "table", "--tables", "II")
    header, _, row = [line for line in table.splitlines() if line.startswith("|")][:3]
    columns = [c.strip() for c in header.strip("|").split("|")]
    assert columns[:5] == ["policy", "single pear", "single mustard", "single tomato", "single fake"]
    assert [c.strip() for c in row.strip("|").split("|")][4] == "1.000 [0.21, 1.00] n=1"


@pytest.mark.slow
def test_new_target_previews(checkout, tmp_path):
    out = ood_bench(checkout, tmp_path, "preview", f"single/{FAKE}/004", "--out", "fake.png")
    assert Path(out.strip()) == Path("fake.png") and (tmp_path / "fake.png").stat().st_size > 10_000
