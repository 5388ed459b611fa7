"""The built wheel, installed outside the checkout, works from another project's folder: data files are
package resources, and runs land in that folder's ./results."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ood_bench.benchmark import suites

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[1]

USE_AS_A_LIBRARY = """
import gymnasium as gym
import numpy as np
import ood_bench
from ood_bench.benchmark import suites
env = gym.make("ood_bench:OodBench-PickObject-v0")
obs, info = env.reset(options={"episode": suites.find_episode("distractor/tomato_soup_can/017").spec})
obs, reward, terminated, truncated, info = env.step(np.zeros(7))
print(ood_bench.__file__, env.unwrapped.get_language_instruction(), bool(info["success"]))
env.close()
"""


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(site folder with the wheel installed, environment that puts it first on sys.path)."""
    root = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(root / "dist"), str(REPO)], check=True, capture_output=True, text=True)
    wheel = next((root / "dist").glob("ood_bench-*.whl"))
    site = root / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q", "--target", str(site),
                    str(wheel)], check=True, capture_output=True, text=True)
    env = {k: v for k, v in os.environ.items() if k not in ("OOD_BENCH_RESULTS", "OOD_BENCH_POLICY_DIR")}
    env["PYTHONPATH"] = str(site)
    return site, env


def run(args, cwd, env, timeout=600):
    proc = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_installed_wheel_from_another_project(installed, tmp_path):
    site, env = installed
    project = tmp_path / "my_project"
    project.mkdir()
    cli = [str(site / "bin" / "ood-bench")]

    out = run([sys.executable, "-c", USE_AS_A_LIBRARY], project, env)
    module, *rest = out.split()
    assert Path(module).is_relative_to(site)  # the installed package, not the checkout
    assert " ".join(rest[:-1]) == "pick tomato soup can"

    listing = run(cli + ["list"], project, env)
    distractor = len(suites.episodes("distractor"))
    assert f"distractor    {distractor} episodes" in listing and "revla-ds-gradual" in listing

    assert "ReVLA (DS gradual)" in run(cli + ["table", "--paper"], project, env)

    run(cli + ["run", "--episodes", "single/pear/000", "--quiet"], project, env)
    (folder,) = (project / "results").iterdir()
    records = [json.loads(line) for line in (folder / "records.jsonl").read_text().splitlines()]
    assert [r["episode_id"] for r in records] == ["single/pear/000"] and records[0]["error"] == ""
    assert "single pear" in run(cli + ["table", "--tables", "II"], project, env)
    assert (folder / "frames" / "single__pear__000.jpg").is_file()
    run(cli + ["report"], project, env)  # the page's template ships inside the wheel
    page = (project / "report" / "index.html").read_text()
    assert "Table II. OOD success rate" in page and "media/" + folder.name + "/frames/single__pear__000.jpg" in page
    assert (project / "report" / "figures" / "ood_success.svg").is_file()
