"""The recipes of the docs' contributing page, each followed in a temporary copy of the repository, as a new
contributor would: what a recipe says to change is all that changes, and the addition works.

- a YCB target: its catalogue entry, the manifest and the layouts regenerated; nothing else;
- a policy of an existing adapter: one YAML;
- a framework adapter: its adapter module, its name in the registry and one YAML (its pip extra, its environment
  in scripts/setup_policy_env.sh and its tests in .ci/run are checked to be named by the page).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from ood_bench.benchmark import paths

ROOT = Path(__file__).resolve().parents[1]
MIRROR = os.environ.get(paths.ENV_MIRROR)


def copy_of_the_repository(dest: Path) -> Path:
    """The tracked files, in a git repository of their own (so that a test can ask git what changed)."""
    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for rel in tracked:
        if (ROOT / rel).is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, dest / rel)
    git = ["git", "-c", "user.email=t@t", "-c", "user.name=t"]
    subprocess.run(["git", "init", "-q"], cwd=dest, check=True)
    subprocess.run([*git, "add", "-A"], cwd=dest, check=True)
    subprocess.run([*git, "commit", "-q", "-m", "copy"], cwd=dest, check=True)
    return dest


def changed_files(repo: Path) -> set[str]:
    out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=repo, capture_output=True,
                         text=True, check=True).stdout
    return {line[3:] for line in out.splitlines()}


def run_in(repo: Path, *args, env=None, cwd=None, timeout=1200) -> str:
    """A command of the copy (its package first on the path), checked."""
    full = {**os.environ, "PYTHONPATH": f"{repo}{os.pathsep}{ROOT / 'tests'}", **(env or {})}
    full.pop("OOD_BENCH_RESULTS", None)
    proc = subprocess.run([sys.executable, *map(str, args)], cwd=cwd or repo, env=full, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{args}: {proc.stderr[-3000:]}"
    return proc.stdout


def ood_bench(repo, *args, **kw) -> str:
    return run_in(repo, "-m", "ood_bench.cli", *args, **kw)


# the YCB apple as a fourth OOD target (SIMPLER's own apple, "apple", is a distractor)
NEW_TARGET = "ycb_apple"
ENTRY = """# The YCB apple: elpis-lab/YCB_Dataset ycb/apple (models CC BY 4.0, ycbbenchmarks.com)
model: apple
prompt: red apple
kind: fruit
mass_kg: 0.068  # ycb/apple.urdf <inertial><mass>
collision_fit: {tol_m: 0.002, tol_volume: 0.15}
target: {table_ii_column: 4, label: apple}
"""


@pytest.mark.slow
@pytest.mark.skipif(not MIRROR, reason=f"needs the asset mirror (${paths.ENV_MIRROR}) to pin the new scan's files")
def test_a_new_ycb_target_is_its_catalogue_entry_and_regenerated_files(tmp_path):
    repo = copy_of_the_repository(tmp_path / "repo")
    cache = tmp_path / "cache"
    shutil.copytree(paths.cache_dir(), cache)  # what the other objects already have
    env = {paths.ENV_CACHE: str(cache)}
    # the recipe: the catalogue entry, then the manifest, the cache and the new target's layouts
    (repo / "assets" / "ycb" / f"{NEW_TARGET}.yaml").write_text(ENTRY)
    run_in(repo, "scripts/make_asset_manifest.py", "--mirror", MIRROR, env=env)
    ood_bench(repo, "assets", "fetch", "--mirror", MIRROR, env=env)
    ood_bench(repo, "assets", "prepare", env=env)
    layouts = [f"distractor/{NEW_TARGET}/{k:03d}" for k in range(36)]
    run_in(repo, "scripts/generate_distractor_layouts.py", "--only", *layouts, env=env)
    assert changed_files(repo) == {f"assets/ycb/{NEW_TARGET}.yaml", "assets/manifest.json",
                                   "scenes/distractor_layouts.json"}
    manifest = {f["path"] for f in json.loads((repo / "assets" / "manifest.json").read_text())["files"]}
    assert {"ycb/apple.urdf", "ycb/apple/textured.obj"} <= manifest

    listing = ood_bench(repo, "list", "suites", env=env)
    assert f"single        144 episodes  pear, mustard_bottle, tomato_soup_can, {NEW_TARGET}" in listing
    assert "distractor    144 episodes" in listing
    episodes = ood_bench(repo, "list", "episodes", "--suite", "single", "--target", NEW_TARGET, env=env).splitlines()
    assert len(episodes) == 36 and all("pick red apple" in line for line in episodes)
    work = tmp_path / "work"
    work.mkdir()
    ood_bench(repo, "run", "--episodes", f"single/{NEW_TARGET}/004", f"distractor/{NEW_TARGET}/004", "--suite", "ood",
              "--max-steps", "3", "--quiet", env=env, cwd=work)
    (run,) = (work / "results").iterdir()
    records = [json.loads(line) for line in (run / "records.jsonl").read_text().splitlines()]
    assert sorted(r["episode_id"] for r in records) == [f"distractor/{NEW_TARGET}/004", f"single/{NEW_TARGET}/004"]
    assert all(r["error"] == "" and r["target"] == NEW_TARGET and r["steps"] == 3 for r in records)
    table = ood_bench(repo, "table", "--tables", "II", env=env, cwd=work)
    header = next(line for line in table.splitlines() if line.startswith("| policy"))
    assert "single apple" in header and "distr. apple" in header


@pytest.mark.slow
def test_a_policy_of_an_existing_adapter_is_one_yaml(tmp_path):
    repo = copy_of_the_repository(tmp_path / "repo")
    config = (repo / "policies" / "scripted.yaml").read_text()
    (repo / "policies" / "careful-oracle.yaml").write_text(
        config.replace("name: scripted", "name: careful-oracle").replace("display_name: Scripted oracle",
                                                                         "display_name: Careful oracle")
        .replace("lift_speed_m: 0.015", "lift_speed_m: 0.01"))
    assert changed_files(repo) == {"policies/careful-oracle.yaml"}
    listing = ood_bench(repo, "list", "policies")
    assert "careful-oracle" in listing and "Careful oracle" in listing
    work = tmp_path / "work"
    work.mkdir()
    ood_bench(repo, "run", "--policy", "careful-oracle", "--episodes", "single/pear/004", "--max-steps", "2",
              "--quiet", cwd=work)
    (run,) = (work / "results").iterdir()
    (record,) = [json.loads(line) for line in (run / "records.jsonl").read_text().splitlines()]
    assert record["policy"] == "careful-oracle" and record["policy_config"]["lift_speed_m"] == 0.01
    assert "| Careful oracle |" in ood_bench(repo, "table", "--tables", "II", cwd=work)


ADAPTER = '''"""A toy framework adapter: the recipe's shape, with numpy as the framework."""

import numpy as np

from ..base import Policy


class StillPolicy(Policy):
    """Holds still with the gripper open; reads the image as a learned policy would."""

    def reset(self, instruction):
        self._instruction = instruction
        self.steps = 0

    def act(self, observation):
        assert observation["rgb"].shape == (512, 640, 3)
        self.steps += 1
        return np.zeros(7)
'''


@pytest.mark.slow
def test_a_framework_adapter_is_its_module_its_registry_name_and_a_yaml(tmp_path):
    repo = copy_of_the_repository(tmp_path / "repo")
    (repo / "ood_bench" / "policies" / "adapters" / "still.py").write_text(ADAPTER)
    registry = repo / "ood_bench" / "policies" / "registry.py"
    text = registry.read_text()
    assert '    "rt1x": "ood_bench.policies.adapters.rt1x:RT1XPolicy",\n' in text
    registry.write_text(text.replace('    "rt1x": "ood_bench.policies.adapters.rt1x:RT1XPolicy",\n',
                                     '    "rt1x": "ood_bench.policies.adapters.rt1x:RT1XPolicy",\n'
                                     '    "still": "ood_bench.policies.adapters.still:StillPolicy",\n'))
    (repo / "policies" / "still.yaml").write_text("name: still\ndisplay_name: Still\nadapter: still\ncheckpoint: null\n")
    assert changed_files(repo) == {"ood_bench/policies/adapters/still.py", "ood_bench/policies/registry.py",
                                   "policies/still.yaml"}
    work = tmp_path / "work"
    work.mkdir()
    ood_bench(repo, "run", "--policy", "still", "--episodes", "horizontal/000", "--suite", "horizontal",
              "--max-steps", "2", "--quiet", cwd=work)
    (run,) = (work / "results").iterdir()
    (record,) = [json.loads(line) for line in (run / "records.jsonl").read_text().splitlines()]
    assert record["policy"] == "still" and record["error"] == "" and record["steps"] == 2
    # the rest of the recipe, for a framework that needs packages of its own, is named by the page
    page = (ROOT / "docs" / "contributing.md").read_text()
    for named in ("pyproject.toml", "scripts/setup_policy_env.sh", ".ci/run", "ood_bench/policies/registry.py",
                  "tests/policies/test_registry.py"):
        assert named in page, named
