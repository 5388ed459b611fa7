"""Bring your own policy, end to end with the simulator: a SimplerEnv-style class in a file outside the repository

- runs through ``ood-bench run --policy my_policy.py:ToyVLA --suite ood --limit 3`` (from its own folder, two
  workers): its records, run.json, table row and report carry its name and display name, its source (file and
  sha256) is recorded, ``terminate_episode`` ends its episodes, and rerunning resumes;
- is served by ``ood-bench serve --policy my_policy.py:ToyVLA`` from a second virtual environment that holds only
  numpy, PyYAML, msgpack and websockets (no sapien, mani-skill, gymnasium or torch), and the run through
  ``remote://`` is recorded as the same policy with the same outcomes;
- and a wrong class path, a class with neither ``step`` nor ``act``, an action dict without ``world_vector`` or a
  class that takes images of another shape stop the run with one line and exit status 2, recording nothing.

The toy's actions follow the image's colours, so the served run reaching the local run's outcomes also says the
image went over the wire as it was.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import re
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cliutil import one_line_error, ood_bench
from runkit import records_of

sys.path.insert(0, str(Path(__file__).resolve().parent / "policies"))
from byo_files import BROKEN, SIMPLER_TOY, write

REPO = Path(__file__).resolve().parents[1]
SELECTION = ("--suite", "ood", "--limit", "3", "--max-steps", "4", "--quiet")
OUTCOME = ("episode_id", "success", "grasped", "consecutive_grasp", "lifted", "n_lift_significant", "steps", "error")
LIGHT = ("numpy", "yaml", "msgpack", "websockets")  # all `ood_bench.policies` and `ood-bench serve` import

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def toy(tmp_path_factory) -> Path:
    path = write(tmp_path_factory.mktemp("lab"), SIMPLER_TOY)
    assert REPO not in path.resolve().parents
    return path


@pytest.fixture(scope="module")
def local_run(toy, tmp_path_factory) -> Path:
    results = tmp_path_factory.mktemp("results")
    proc = ood_bench("run", "--policy", "my_policy.py:ToyVLA", *SELECTION, "--workers", "2", "--results-dir", results,
                     cwd=toy.parent)
    assert proc.returncode == 0, proc.stderr
    return results


def _folder(results: Path) -> Path:
    (folder,) = [p for p in results.iterdir() if p.is_dir()]
    return folder


def test_a_simpler_style_file_runs_as_a_named_policy_does(toy, local_run, tmp_path):
    folder = _folder(local_run)
    sha = hashlib.sha256(toy.read_bytes()).hexdigest()
    assert folder.name.startswith("toy-vla__ood__")
    meta = json.loads((folder / "run.json").read_text())
    assert (meta["policy"], meta["policy_display_name"]) == ("toy-vla", "Toy VLA")
    assert meta["policy_source"] == f"{toy.resolve()}:ToyVLA (sha256 {sha})"
    assert meta["policy_config"]["adapter"] == f"{toy.resolve()}:ToyVLA"
    rows = records_of(folder)
    assert len(rows) == 3 and {(r["policy"], r["policy_display_name"], r["obs_mode"]) for r in rows} == {
        ("toy-vla", "Toy VLA", "rgb+segmentation")}
    assert {r["policy_config"]["source"]["sha256"] for r in rows} == {sha}
    assert {(r["steps"], r["error"]) for r in rows} == {(3, "")}  # terminate_episode at its step 3 of at most 4
    table = ood_bench("table", "--results-dir", local_run, "--format", "csv")
    assert table.returncode == 0 and "Toy VLA" in table.stdout, table.stdout + table.stderr
    report = ood_bench("report", "--results-dir", local_run, "--out", tmp_path / "report")
    assert report.returncode == 0, report.stderr
    html = (tmp_path / "report" / "index.html").read_text()
    assert "Toy VLA" in html and "toy-vla" in html and sha in html
    again = ood_bench("run", "--policy", f"{toy}:ToyVLA", *SELECTION, "--results-dir", local_run)
    assert again.returncode == 0 and "(0 run now, 3 recorded before, 0 errors)" in again.stdout, again.stdout


def _light_venv(folder: Path) -> Path:
    """A virtual environment with only the packages ``ood_bench.policies`` needs, linked from this one (no
    network: the same wheels the simulator's environment installed); ood-bench itself from the checkout."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True, timeout=120)
    site = folder / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    for name in LIGHT:
        package = Path(importlib.import_module(name).__file__).parent
        for path in package.parent.glob(f"{package.name}*"):  # the package, its .libs and dist-info
            (site / path.name).symlink_to(path)
    python = folder / "bin" / "python"
    probe = "import importlib.util as u; print([m for m in ('sapien', 'mani_skill', 'gymnasium', 'torch') if u.find_spec(m)])"
    assert subprocess.run([str(python), "-c", probe], capture_output=True, text=True, check=True,
                          env=_light_env()).stdout.strip() == "[]"
    return python


def _light_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    return {**env, "PYTHONPATH": str(REPO)}


class _Served:
    """``python -m ood_bench.cli serve --policy my_policy.py:ToyVLA --port 0`` from ``python``, in the file's folder."""

    def __init__(self, python: Path, policy: str, cwd: Path):
        self.proc = subprocess.Popen([str(python), "-m", "ood_bench.cli", "serve", "--policy", policy, "--port", "0"],
                                     cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_light_env())
        line, deadline = "", time.monotonic() + 120
        while "remote://" not in line:
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise AssertionError(f"serve did not start: {line}{self.proc.stderr.read()[-3000:]}")
            if select.select([self.proc.stdout], [], [], 1.0)[0]:
                line = self.proc.stdout.readline()
        self.first_line, self.uri = line, line.split()[-1]

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def test_served_from_an_environment_without_the_simulator(toy, local_run, tmp_path):
    python = _light_venv(tmp_path / "venv-model")
    served = _Served(python, "my_policy.py:ToyVLA", toy.parent)
    try:
        assert served.first_line.startswith("serving toy-vla ")
        results = tmp_path / "results"
        proc = ood_bench("run", "--policy", served.uri, *SELECTION, "--results-dir", results)
        assert proc.returncode == 0, proc.stderr
    finally:
        served.close()
    folder = _folder(results)
    assert folder.name.startswith("toy-vla__ood__")  # the served class's name, not the address
    meta = json.loads((folder / "run.json").read_text())
    assert (meta["policy"], meta["policy_display_name"], meta["policy_address"]) == ("toy-vla", "Toy VLA", served.uri)
    assert meta["policy_description"]["wraps"].endswith(":ToyVLA")
    assert meta["policy_source"] == json.loads((_folder(local_run) / "run.json").read_text())["policy_source"]
    remote, local = records_of(folder), records_of(_folder(local_run))
    assert {(r["policy"], r["policy_address"]) for r in remote} == {("toy-vla", served.uri)}
    assert sorted(tuple(r[k] for k in OUTCOME) for r in remote) == sorted(tuple(r[k] for k in OUTCOME) for r in local)


@pytest.mark.parametrize("policy, message", [
    ("{lab}/nowhere.py:ToyVLA", "no policy file .*nowhere.py"),
    ("{broken}:NeitherStepNorAct", "NeitherStepNorAct is not a Policy subclass and has no step"),
    ("{broken}:NoWorldVector", "NoWorldVector.step returned an action dict without 'world_vector'"),
    ("{broken}:WantsOtherImages", r"takes images of shape \(480, 640, 3\).*\(512, 640, 3\)"),
])
def test_a_broken_policy_stops_the_run_with_one_line_and_no_record(policy, message, tmp_path):
    broken = write(tmp_path / "lab", BROKEN, "broken.py")
    results = tmp_path / "results"
    proc = ood_bench("run", "--policy", policy.format(lab=broken.parent, broken=broken), "--suite", "ood", "--limit", "1",
                     "--max-steps", "2", "--results-dir", results, "--quiet")
    line = one_line_error(proc)
    assert re.search(message, line), line
    recorded = [p for p in results.glob("*/records.jsonl") if p.read_text().strip()] if results.exists() else []
    assert recorded == []
