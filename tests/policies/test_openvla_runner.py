"""One full episode through `ood-bench run` with an OpenVLA-architecture checkpoint (the tiny test model)."""

import json
import os
import subprocess
import sys

import pytest
import yaml

pytest.importorskip("transformers", reason="the OpenVLA loading test needs transformers")
from test_openvla_tiny import tiny_checkpoint  # noqa: E402,F401  (the fixture)

from ood_bench.policies.registry import policy_dir  # noqa: E402


@pytest.mark.slow
def test_tiny_openvla_runs_a_full_episode_through_the_runner(tmp_path, tiny_checkpoint):  # noqa: F811
    folder = tmp_path / "policies"
    folder.mkdir()
    config = yaml.safe_load((policy_dir() / "openvla.yaml").read_text())
    config.update(name="tiny-openvla", display_name="Tiny OpenVLA", checkpoint=str(tiny_checkpoint), device="cpu",
                  dtype="float32", attn_implementation="eager")
    (folder / "tiny-openvla.yaml").write_text(yaml.safe_dump(config))
    env = {**os.environ, "OOD_BENCH_POLICY_DIR": str(folder)}
    proc = subprocess.run([sys.executable, "-m", "ood_bench.cli", "run", "--policy", "tiny-openvla", "--episodes",
                           "single/tomato_soup_can/004", "--results-dir", str(tmp_path / "results"), "--quiet"],
                          capture_output=True, text=True, env=env, timeout=900)
    assert proc.returncode == 0, proc.stderr
    run = next((tmp_path / "results").iterdir())
    (record,) = [json.loads(line) for line in (run / "records.jsonl").read_text().splitlines()]
    assert record["error"] == "" and record["steps"] == 80 and record["policy"] == "tiny-openvla"
    assert record["policy_config"]["checkpoint"] == str(tiny_checkpoint)
    assert record["prompt"] == "pick tomato soup can"
    meta = json.loads((run / "run.json").read_text())
    assert meta["policy_config"]["prompt_format"] == "raw"
