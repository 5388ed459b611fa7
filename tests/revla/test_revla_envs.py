"""ReVLA's tools across the two environments, as a user runs them: .venv-openvla (torch, transformers 4.40.1, timm)
merges and probes, .venv (the simulator) renders and runs episodes.

- the timm tests (test_merge.py, test_probe_encoders.py, test_schedule.py) pass inside .venv-openvla;
- a checkpoint merged there (`ood-bench revla merge`, alpha 0.3) is served by `ood-bench serve` from it, an episode
  runs through `ood-bench run --policy remote://...` from .venv, and the served action equals the merged model's
  called directly in .venv-openvla;
- `ood-bench probe depth --policy openvla --checkpoint <tiny>` in .venv-openvla on scenes rendered in .venv puts
  its results beside a control's probed in .venv.

Without .venv-openvla (`bash scripts/setup_policy_env.sh openvla --with-tests`) these skip, unless
OOD_BENCH_REQUIRE_POLICY_ENVS=1 (CI) makes that a failure.
"""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
IN_ENV_TESTS = ["test_merge.py", "test_probe_encoders.py", "test_schedule.py"]

pytestmark = pytest.mark.slow


def _unusable(message: str):
    if os.environ.get("OOD_BENCH_REQUIRE_POLICY_ENVS") == "1":
        pytest.fail(message)
    pytest.skip(message)


def openvla_env() -> Path:
    """.venv-openvla's bin/, where timm imports (OpenVLA's own code imports it), or a skip (CI: a failure)."""
    python = REPO / ".venv-openvla" / "bin" / "python"
    if not python.exists():
        _unusable(".venv-openvla is not built: bash scripts/setup_policy_env.sh openvla --with-tests")
    probe = subprocess.run([str(python), "-c", "import timm"], capture_output=True, text=True, env=_env(), timeout=300)
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["?"])[-1]
        _unusable(f"timm does not import in .venv-openvla ({last}), so neither do OpenVLA's checkpoints: its torchvision "
                  f"must be the build of its torch (a CUDA torchvision beside a CPU torch fails so)")
    return python.parent


def _env(**extra: str) -> dict[str, str]:
    """This checkout first on the path (whatever the environment's editable install points at), the tiny models
    next, anything the caller's PYTHONPATH had after them."""
    env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_ENV"}
    inherited = [env["PYTHONPATH"]] if env.get("PYTHONPATH") else []
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "tests" / "policies"), str(HERE), *inherited])
    return {**env, **extra}


def _check(proc: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert proc.returncode == 0, f"{proc.args}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def _run(*args, timeout=600, **env) -> subprocess.CompletedProcess:
    return _check(subprocess.run([str(a) for a in args], cwd=REPO, capture_output=True, text=True, env=_env(**env),
                                 timeout=timeout))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The tiny dinosiglip checkpoint, built in .venv-openvla, and its merge at alpha 0.3 (DS)."""
    bin_dir = openvla_env()
    root = tmp_path_factory.mktemp("revla_envs")
    paths = json.loads(_run(bin_dir / "python", "-m", "tiny_openvla.build_dinosiglip", root / "tiny").stdout)
    _run(bin_dir / "ood-bench", "revla", "merge", paths["checkpoint"], "--out", root / "revla-ds-03", "--alpha", "0.3",
         "--encoders", Path(paths["dino"]).parent, "--name", "tiny-revla-ds-03")
    return dict(paths, merged=root / "revla-ds-03", root=root, bin=bin_dir)


def test_the_timm_tests_pass_inside_the_openvla_environment():
    bin_dir = openvla_env()
    proc = _run(bin_dir / "python", "-m", "pytest", "-q", "-p", "no:cacheprovider", *[HERE / f for f in IN_ENV_TESTS],
                timeout=1200)
    summary = proc.stdout.strip().splitlines()[-1]
    assert "passed" in summary and "skipped" not in summary and "failed" not in summary, proc.stdout[-3000:]


class _Serving:
    def __init__(self, bin_dir: Path, policy: str, policies: Path):
        self.proc = subprocess.Popen([str(bin_dir / "ood-bench"), "serve", "--policy", policy, "--port", "0"], cwd=REPO,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env=_env(OOD_BENCH_POLICY_DIR=str(policies)))
        deadline, line = time.monotonic() + 180, ""
        while "remote://" not in line:
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise AssertionError(f"ood-bench serve did not start: {line}{self.proc.stderr.read()[-3000:]}")
            if select.select([self.proc.stdout], [], [], 1.0)[0]:
                line = self.proc.stdout.readline()
        self.uri = line.split()[-1]

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


DIRECT = """
import sys, numpy as np
from ood_bench.policies import make_policy
policy = make_policy("openvla", checkpoint=sys.argv[1], dtype="float32", device="cpu")
policy.reset("pick pear")
frame = np.load(sys.argv[2])["frame"]
np.save(sys.argv[3], policy.act({"rgb": frame, "instruction": "pick pear", "step": 0, "state": {}}))
"""


def test_the_merged_checkpoint_is_served_and_answers_an_action(tiny, tmp_path):
    from ood_bench.policies import make_policy

    config = yaml.safe_load((tiny["merged"] / "policy.yaml").read_text())
    config.update(device="cpu", dtype="float32")
    policies = tmp_path / "policies"
    policies.mkdir()
    (policies / f"{config['name']}.yaml").write_text(yaml.safe_dump(config))
    server = _Serving(tiny["bin"], config["name"], policies)
    try:
        results = tmp_path / "results"
        _run(sys.executable, "-m", "ood_bench.cli", "run", "--policy", server.uri, "--episodes", "single/pear/004",
             "--max-steps", "3", "--results-dir", results, "--quiet")
        (run,) = results.iterdir()
        (record,) = [json.loads(line) for line in (run / "records.jsonl").read_text().splitlines()]
        assert record["error"] == "" and record["steps"] == 3
        assert record["policy"] == "tiny-revla-ds-03" and record["policy_config"]["checkpoint"] == str(tiny["merged"].resolve())
        frame = np.random.default_rng(3).integers(0, 256, (512, 640, 3), dtype=np.uint8)
        remote = make_policy(server.uri)
        try:
            remote.reset("pick pear")
            served = remote.act({"rgb": frame, "instruction": "pick pear", "step": 0, "state": {}})
        finally:
            remote.close()
    finally:
        server.close()
    np.savez(tmp_path / "frame.npz", frame=frame)
    script = tmp_path / "direct.py"
    script.write_text(DIRECT)
    _run(tiny["bin"] / "python", script, tiny["merged"], tmp_path / "frame.npz", tmp_path / "direct.npy")
    direct = np.load(tmp_path / "direct.npy")
    assert served.shape == (7,) and np.all(np.isfinite(served))
    np.testing.assert_allclose(served, direct, atol=1e-6)


def test_a_policy_s_encoder_is_probed_on_the_rendered_scenes(tiny, probe_data, tmp_path):
    out = tmp_path / "probe"
    _run(tiny["bin"] / "ood-bench", "probe", "depth", "--data", probe_data, "--out", out, "--policy", "openvla",
         "--checkpoint", tiny["checkpoint"], "--label", "tiny-openvla", "--quiet")
    _run(tiny["bin"] / "ood-bench", "probe", "depth", "--data", probe_data, "--out", out, "--policy", "openvla",
         "--checkpoint", tiny["merged"], "--label", "tiny-revla-ds-03", "--quiet")
    _run(sys.executable, "-m", "ood_bench.cli", "probe", "depth", "--data", probe_data, "--out", out, "--encoder",
         "control:depth", "--quiet")
    runs = {r["label"]: r for r in json.loads((out / "probe.json").read_text())["runs"].values()}
    assert set(runs) == {"tiny-openvla", "tiny-revla-ds-03", "control:depth"}
    for run in runs.values():
        assert set(run["test"]) == {"horizontal", "vertical", "standing", "single", "distractor", "all"}
    assert runs["control:depth"]["test"]["all"]["all"]["delta1"] > 0.9
    print("\n" + "; ".join(f"{k}: delta1 {v['test']['all']['all']['delta1']:.3f}" for k, v in runs.items()))
