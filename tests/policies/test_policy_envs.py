"""Each framework in its own environment, behind `ood-bench serve`, driven by the simulator's .venv.

For OpenVLA (.venv-openvla: transformers 4.40.1) and RT-1-X (.venv-rt1: tensorflow 2.15, tf-agents 0.19):

- the framework's own tests (tiny models through the adapters' real loading paths, the TF resize checks)
  pass inside its environment;
- a tiny model built there is served by ``ood-bench serve`` from it, one full episode runs through
  ``ood-bench run --policy remote://127.0.0.1:PORT`` from .venv, and the record carries the served
  policy's protocol; the same episode rolled out again through the served policy is recorded step by step
  and its actions equal what the model returns when its framework is called directly on those frames.

The environments come from ``bash scripts/setup_policy_env.sh NAME --with-tests``; without them these tests
skip, unless ``OOD_BENCH_REQUIRE_POLICY_ENVS=1`` (CI) turns the skip into a failure.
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

from ood_bench.benchmark.rotations import euler_xyz_to_axis_angle
from ood_bench.policies import conversions, make_policy
from ood_bench.policies.base import Policy
from ood_bench.policies.registry import policy_dir

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
EPISODE = "single/tomato_soup_can/004"
REQUIRE_ENV = "OOD_BENCH_REQUIRE_POLICY_ENVS"

IN_ENV_TESTS = {
    "openvla": ["test_openvla_tiny.py", "test_checkpoints.py", "test_remote.py", "test_serving.py", "test_import_light.py"],
    "rt1": ["test_rt1_tiny.py", "test_resize_tensorflow.py", "test_import_light.py"],
}

pytestmark = pytest.mark.slow


def policy_env(name: str) -> Path:
    """The bin/ folder of .venv-<name>, or a skip (a failure under OOD_BENCH_REQUIRE_POLICY_ENVS=1)."""
    python = REPO / f".venv-{name}" / "bin" / "python"
    if not python.exists():
        message = f".venv-{name} is not built: bash scripts/setup_policy_env.sh {name} --with-tests"
        if os.environ.get(REQUIRE_ENV) == "1":
            pytest.fail(message)
        pytest.skip(message)
    return python.parent


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return {**env, "PYTHONPATH": str(HERE), "TF_CPP_MIN_LOG_LEVEL": "2", **extra}


def _check(proc: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert proc.returncode == 0, f"{proc.args}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.mark.parametrize("name", sorted(IN_ENV_TESTS))
def test_framework_tests_pass_inside_its_environment(name):
    bin_dir = policy_env(name)
    files = [str(HERE / f) for f in IN_ENV_TESTS[name]]
    proc = _check(subprocess.run([str(bin_dir / "python"), "-m", "pytest", "-q", "-p", "no:cacheprovider", *files],
                                 cwd=REPO, capture_output=True, text=True, env=_env(), timeout=900))
    summary = proc.stdout.strip().splitlines()[-1]
    assert "passed" in summary and "skipped" not in summary and "failed" not in summary, proc.stdout[-3000:]


# --- one served episode per framework --------------------------------------------------------


def _tiny_model(name: str, bin_dir: Path, folder: Path) -> dict:
    """Build the tiny model inside the framework's environment; returns the config settings pointing at it."""
    if name == "openvla":
        _check(subprocess.run([str(bin_dir / "python"), "-m", "tiny_openvla.build", str(folder)], cwd=REPO,
                              capture_output=True, text=True, env=_env(), timeout=300))
        return {"base": "openvla", "checkpoint": str(folder), "device": "cpu", "dtype": "float32"}
    _check(subprocess.run([str(bin_dir / "python"), str(HERE / "tiny_rt1.py"), str(folder)], cwd=REPO,
                          capture_output=True, text=True, env=_env(), timeout=300))
    return {"base": "rt-1-x", "checkpoint": str(folder / "policy"), "language_encoder": str(folder / "encoder")}


class _Serving:
    """``ood-bench serve --port 0`` from a policy environment; the port is read from its first line."""

    def __init__(self, bin_dir: Path, policy: str, policies: Path):
        self.proc = subprocess.Popen([str(bin_dir / "ood-bench"), "serve", "--policy", policy, "--port", "0"],
                                     cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     env=_env(OOD_BENCH_POLICY_DIR=str(policies)))
        deadline = time.monotonic() + 180
        line = ""
        while "remote://" not in line:
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise AssertionError(f"ood-bench serve did not start: {line}{self.proc.stderr.read()[-3000:]}")
            if select.select([self.proc.stdout], [], [], 1.0)[0]:
                line = self.proc.stdout.readline()
        self.uri = line.split()[-1]
        assert self.uri.startswith("remote://127.0.0.1:")

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class _Recording(Policy):
    """Passes everything to ``inner`` and keeps each observation's image and the action returned."""

    def __init__(self, inner: Policy):
        super().__init__({"name": "recording"})
        self.inner, self.frames, self.actions = inner, [], []

    def reset(self, instruction):
        self.inner.reset(instruction)

    def act(self, observation):
        action = self.inner.act(observation)
        self.frames.append(np.asarray(observation["rgb"]).copy())
        self.actions.append(np.asarray(action, dtype=np.float64))
        return action

    def should_terminate(self):
        return self.inner.should_terminate()

    def close(self):
        self.inner.close()


def _expected_actions(name: str, direct: dict) -> np.ndarray:
    """SimplerEnv's post-processing of the model's raw outputs, step by step."""
    if name == "openvla":
        gripper = conversions.StickyGripper(15)
        return np.stack([conversions.assemble_action(raw[:3], euler_xyz_to_axis_angle(*raw[3:6]),
                                                     gripper.step(raw[6])) for raw in direct["raw"]])
    return np.stack([
        conversions.assemble_action(world.reshape(3), conversions.rt1_axis_angle(rotation.reshape(3)),
                                    conversions.deadband(float(np.ravel(grip)[0]), 1e-2))
        for world, rotation, grip in zip(direct["world_vector"], direct["rotation_delta"],
                                         direct["gripper_closedness_action"])
    ])


@pytest.mark.parametrize("name", ["openvla", "rt1"])
def test_served_episode_matches_the_model_called_directly(name, tmp_path):
    from ood_bench.benchmark import protocol as benchmark_protocol
    from ood_bench.benchmark import suites
    from ood_bench.run.rollout import make_env, rollout

    bin_dir = policy_env(name)
    settings = _tiny_model(name, bin_dir, tmp_path / "model")
    base = settings.pop("base")
    config = yaml.safe_load((policy_dir() / f"{base}.yaml").read_text())
    served_name = f"tiny-{base}"
    config.update(name=served_name, display_name=f"Tiny {config['display_name']}", **settings)
    policies = tmp_path / "policies"
    policies.mkdir()
    (policies / f"{served_name}.yaml").write_text(yaml.safe_dump(config))

    server = _Serving(bin_dir, served_name, policies)
    try:
        # 1. one full episode through `ood-bench run --policy remote://...` from .venv
        results = tmp_path / "results"
        _check(subprocess.run([sys.executable, "-m", "ood_bench.cli", "run", "--policy", server.uri, "--episodes",
                               EPISODE, "--results-dir", str(results), "--quiet"],
                              capture_output=True, text=True, timeout=900))
        (run,) = results.iterdir()
        (record,) = [json.loads(line) for line in (run / "records.jsonl").read_text().splitlines()]
        assert record["error"] == "" and record["steps"] == 80
        assert (record["sim_freq"], record["control_freq"], record["max_steps"]) == (513, 3, 80)
        # recorded as the served policy, with the address as a field of its own
        assert (record["policy"], record["policy_display_name"], record["policy_address"]) == (
            served_name, config["display_name"], server.uri)
        assert record["policy_config"]["checkpoint"] == settings["checkpoint"]
        meta = json.loads((run / "run.json").read_text())
        assert run.name.startswith(f"{served_name}__") and meta["policy"] == served_name
        assert meta["protocol"] == record["policy_config"]["protocol"] == {"sim_freq": 513, "control_freq": 3,
                                                                           "max_episode_steps": 80}
        table = _check(subprocess.run([sys.executable, "-m", "ood_bench.cli", "table", "--results-dir", str(results),
                                       "--tables", "II"], capture_output=True, text=True, timeout=300))
        assert f"| {config['display_name']} |" in table.stdout and "remote://" not in table.stdout

        # 2. the same episode again, recorded step by step through the served policy
        remote = make_policy(server.uri)
        protocol = benchmark_protocol.resolve(remote.describe()["protocol"])
        env = make_env(protocol)
        recording = _Recording(remote)
        try:
            outcome = rollout(env, recording, suites.find_episode(EPISODE), protocol.max_episode_steps)
        finally:
            env.close()
            recording.close()
    finally:
        server.close()
    for key in ("error", "steps", "success", "grasped", "consecutive_grasp", "lifted", "n_lift_significant"):
        assert outcome[key] == record[key], key  # deterministic: the run above took the same actions

    # 3. the model called directly through its framework on the recorded frames
    frames = tmp_path / "frames.npz"
    np.savez(frames, frames=np.stack(recording.frames))
    direct_out = tmp_path / "direct.npz"
    model_args = [settings["checkpoint"]] if name == "openvla" else [settings["checkpoint"], settings["language_encoder"]]
    _check(subprocess.run([str(bin_dir / "python"), str(HERE / "direct_model_calls.py"), name, *model_args,
                           suites.find_episode(EPISODE).prompt, str(frames), str(direct_out)],
                          cwd=REPO, capture_output=True, text=True, env=_env(), timeout=600))
    direct = dict(np.load(direct_out))
    actions = np.stack(recording.actions)
    assert actions.shape == (80, 7) and np.ptp(actions[:, :3], axis=0).max() > 0  # the actions do vary
    np.testing.assert_allclose(actions, _expected_actions(name, direct), atol=1e-5)
