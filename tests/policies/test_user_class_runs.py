"""A run of a user's class (``--policy FILE.py:Class``) through the real runner and rollout, the simulator replaced by
a stand-in (tests/test_byo_policy.py runs the real one): recorded and tabled under the class's name, its source
(file, sha256) in run.json and every record, resumed only with the same code, ``terminate_episode`` ending an
episode after its step, and a broken contract stopping the run with no record of its episode."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
from byo_files import BROKEN, SIMPLER_TOY, write

from ood_bench.benchmark import records, suites
from ood_bench.benchmark.records import RunError
from ood_bench.policies.base import PolicyContractError
from ood_bench.results import render_tables
from ood_bench.run import executors, runner

EPISODES = [suites.find_episode(e) for e in ("single/pear/004", "single/tomato_soup_can/004")]


class _StandInEnv:
    """What the rollout reads of the env: an image, SIMPLER's info, and success once the gripper closed twice."""

    control_freq = 3

    def reset(self, options=None):
        self.closed = 0
        return {"sensor_data": True}, self._info()

    def step(self, action):
        self.closed += action[6] > 0
        return {"sensor_data": True}, 0.0, False, False, self._info()

    def _info(self):
        return dict(success=self.closed >= 2, lifted_object=self.closed >= 2, is_grasped=self.closed > 0,
                    episode_stats=dict(grasped=self.closed > 0, consec_grasp=False, n_lift_significant=0))

    def overhead_rgb(self, obs):
        return np.full((512, 640, 3), 90, np.uint8)

    def privileged_state(self):
        return {}

    def close(self):
        pass


@pytest.fixture
def stand_in_simulator(monkeypatch):
    monkeypatch.setattr(executors, "make_env", lambda protocol, obs_mode: _StandInEnv())
    monkeypatch.setattr(runner, "preflight", lambda episodes: None)


def _run(policy, results, **options):
    config = runner.RunConfig(policy=policy, suite="single", episodes=EPISODES, results_root=results,
                              selection={"episodes": [e.id for e in EPISODES]}, progress=False, **options)
    return runner.run(config, log=lambda *a: None)


def test_a_class_in_a_file_is_recorded_tabled_and_resumed_as_itself(tmp_path, stand_in_simulator):
    toy = write(tmp_path / "elsewhere", SIMPLER_TOY)
    spec, results = f"{toy}:ToyVLA", tmp_path / "results"
    summary = _run(spec, results)
    assert (summary.ran, summary.successes, summary.errors) == (2, 2, 0)
    assert summary.folder.name.startswith("toy-vla__single__")
    sha = hashlib.sha256(toy.read_bytes()).hexdigest()
    meta = json.loads((summary.folder / "run.json").read_text())
    assert (meta["policy"], meta["policy_display_name"], meta["policy_address"]) == ("toy-vla", "Toy VLA", None)
    assert meta["policy_source"] == f"{toy.resolve()}:ToyVLA (sha256 {sha})"
    rows = records.read_records(summary.folder / "records.jsonl")
    assert {(r["policy"], r["policy_display_name"], r["policy_config"]["source"]["sha256"]) for r in rows} == {
        ("toy-vla", "Toy VLA", sha)}
    assert {r["steps"] for r in rows} == {3}  # terminate_episode at its third step ended each episode there
    assert "Toy VLA" in render_tables(records.load_records(results), fmt="csv")

    assert _run(spec, results).already_done == 2  # the same code: resumed
    renamed = _run(spec, results, policy_name="toy-vla-ft")  # --name: a run and a table row of its own
    assert renamed.folder.name.startswith("toy-vla-ft__") and renamed.ran == 2
    assert set(records.load_records(results)["policy"]) == {"toy-vla", "toy-vla-ft"}

    toy.write_text(toy.read_text().replace("gain=0.05", "gain=0.07"))
    with pytest.raises(RunError, match="holds another run .policy_source") as error:
        _run(spec, results)  # other code: never mixed into the records of the first
    assert "\n" not in str(error.value)
    assert _run(spec, results, overwrite=True).ran == 2


def test_a_broken_contract_stops_the_run_and_records_nothing(tmp_path, stand_in_simulator):
    spec, results = f"{write(tmp_path, BROKEN)}:NoWorldVector", tmp_path / "results"
    with pytest.raises(PolicyContractError, match="without 'world_vector'.*single/pear/004.*the run stops") as error:
        _run(spec, results)
    assert "\n" not in str(error.value)
    folder = results / next(p.name for p in results.iterdir())
    assert records.read_records(folder / "records.jsonl") == []
