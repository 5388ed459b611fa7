"""A run through ``remote://`` is the served policy's run: its name, display name and config in run.json and every
record, the address a field of its own, its own row in the tables (matched to the paper's by name), and
resumable. The simulator is replaced by a stand-in here (tests/test_run_e2e.py runs the real one)."""

import json
from contextlib import contextmanager

import numpy as np
import pytest
from policy_testkit import CountingPolicy, running_server

from ood_bench.benchmark import records, suites
from ood_bench.policies import PolicyError, make_policy
from ood_bench.policies.registry import POLICY_DIR_ENV
from ood_bench.results import render_tables
from ood_bench.run import executors, runner

EPISODES = [suites.find_episode(e) for e in ("single/pear/004", "single/tomato_soup_can/004")]
COUNTING = "adapter: policy_testkit:CountingPolicy\ncheckpoint: null\n"


class _StandInEnv:
    def close(self):
        pass


def _stand_in_rollout(env, policy, episode, max_steps=None, video=None, frame=None):
    """One reset and one step of the policy; success when its gripper value is positive."""
    policy.reset(episode.prompt)
    action = policy.act({"rgb": np.zeros((4, 4, 3), np.uint8), "instruction": episode.prompt, "step": 0})
    return dict(success=bool(action[6] > 0), grasped=True, consecutive_grasp=False, lifted=False,
                n_lift_significant=0, steps=1, seconds=0.0, error="")


@pytest.fixture
def no_simulator(monkeypatch):
    monkeypatch.setattr(executors, "make_env", lambda protocol, obs_mode: _StandInEnv())
    monkeypatch.setattr(executors, "rollout", _stand_in_rollout)
    monkeypatch.setattr(runner, "preflight", lambda episodes: None)


@pytest.fixture
def served_configs(tmp_path, monkeypatch):
    """Two policy configs the server side builds from; the client side sees no YAML for the first."""
    folder = tmp_path / "server-policies"
    folder.mkdir()
    (folder / "counting-a.yaml").write_text(f"name: counting-a\ndisplay_name: Counting A\n{COUNTING}gripper: 0.5\n")
    # a stand-in served under a name of the paper's rows: its records must be matched to that row
    (folder / "openvla.yaml").write_text(f"name: openvla\ndisplay_name: OpenVLA\n{COUNTING}gripper: -0.5\n"
                                         "protocol: {sim_freq: 501}\n")
    monkeypatch.setenv(POLICY_DIR_ENV, str(folder))
    return folder


@contextmanager
def serving(name, port, monkeypatch, client_policy_dir):
    policy = make_policy(name)  # built from the server's configs, then the client sees only its own
    monkeypatch.setenv(POLICY_DIR_ENV, str(client_policy_dir))
    with running_server(policy, port) as server:
        yield server


def _run(uri, results):
    config = runner.RunConfig(policy=uri, suite="single", episodes=EPISODES, results_root=results,
                              selection={"episodes": [e.id for e in EPISODES]}, progress=False)
    return runner.run(config, log=lambda *a: None)


def test_a_served_policy_is_recorded_and_tabled_as_itself(tmp_path, monkeypatch, no_simulator, served_configs):
    client_policies = tmp_path / "client-policies"
    client_policies.mkdir()
    results = tmp_path / "results"
    with serving("counting-a", 0, monkeypatch, client_policies) as server:
        uri, port = server.uri, server.port
        summary = _run(uri, results)
        assert (summary.ran, summary.already_done) == (2, 0)
        assert summary.folder.name.startswith("counting-a__single__")  # named after the served policy
        meta = json.loads((summary.folder / "run.json").read_text())
        assert (meta["policy"], meta["policy_display_name"], meta["policy_address"]) == ("counting-a", "Counting A", uri)
        assert meta["policy_config"]["gripper"] == 0.5 and meta["policy_description"]["class"].endswith("CountingPolicy")
        assert meta["protocol"] == {"sim_freq": 513, "control_freq": 3, "max_episode_steps": 80}
        for record in records.read_records(summary.folder / records.RECORDS_FILE):
            assert (record["policy"], record["policy_display_name"], record["policy_address"]) == (
                "counting-a", "Counting A", uri)
            assert record["policy_config"]["name"] == "counting-a" and record["sim_freq"] == 513

        resumed = _run(uri, results)  # the same command again: the same run, nothing left to do
        assert (resumed.folder, resumed.ran, resumed.already_done) == (summary.folder, 0, 2)

    monkeypatch.setenv(POLICY_DIR_ENV, str(served_configs))
    with serving("openvla", port, monkeypatch, client_policies) as server:  # another policy, the same address
        assert server.uri == uri
        other = _run(uri, results)
        assert other.folder != summary.folder and (other.ran, other.already_done) == (2, 0)
        assert json.loads((other.folder / "run.json").read_text())["protocol"]["sim_freq"] == 501

    frame = records.load_records(results)
    assert sorted(set(frame["policy"])) == ["counting-a", "openvla"] and set(frame["policy_address"]) == {uri}
    monkeypatch.setenv(POLICY_DIR_ENV, str(client_policies))  # no YAML here: names from the records
    table = render_tables(frame, compare_paper=True, tables=("II",))
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table.splitlines() if line.startswith("| ")}
    assert "Counting A" in rows and "OpenVLA" in rows and not any("remote://" in r for r in rows)
    assert "(paper 0." in rows["OpenVLA"] and "(paper" not in rows["Counting A"]  # matched to the paper's row
    assert rows["Counting A"].count("1.000 [") >= 1 and rows["OpenVLA"].count("0.000 [") >= 1


class _Anonymous(CountingPolicy):
    def describe(self):  # a server of another version: no name, no config
        return {"protocol": {"sim_freq": 513, "control_freq": 3, "max_episode_steps": 80}}


def test_a_server_that_does_not_say_what_it_serves_is_refused(tmp_path, no_simulator):
    with running_server(_Anonymous()) as server:
        with pytest.raises(PolicyError, match="does not say which policy it serves"):
            _run(server.uri, tmp_path)
    assert not list(tmp_path.iterdir())  # nothing written
