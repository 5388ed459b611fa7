"""The protocol: the benchmark's, stated once in scenes/suites.yaml, and each policy's deviations from it."""

import pytest
import yaml

from ood_bench.benchmark import paths, protocol
from ood_bench.benchmark.protocol import Protocol, ProtocolError
from ood_bench.policies import PolicyError, list_policies, load_policy_config, make_policy
from ood_bench.policies.registry import POLICY_DIR_ENV


def test_the_benchmark_protocol_is_simplers_and_stated_in_the_suites_file():
    stated = yaml.safe_load(paths.data_file("scenes", "suites.yaml").read_text())["protocol"]
    assert protocol.default() == Protocol(**stated) == Protocol(513, 3, 80)
    assert protocol.horizon() == 80 and protocol.default().substeps == 171


def test_every_policy_runs_simpler_envs_protocol_and_only_octo_states_a_deviation():
    for name in list_policies():
        config = load_policy_config(name)
        expected_sim_freq = 501 if name.startswith("octo") else 513  # SimplerEnv's scripts
        assert config["protocol"] == {"sim_freq": expected_sim_freq, "control_freq": 3, "max_episode_steps": 80}
        assert protocol.resolve(config["protocol"]) == Protocol(**config["protocol"])
        stated = yaml.safe_load(paths.data_file("policies", f"{name}.yaml").read_text()).get("protocol")
        # the YAML states only what differs from the benchmark: nothing, or Octo's physics frequency
        assert stated == ({"sim_freq": 501} if name.startswith("octo") else None), name
    assert protocol.resolve(load_policy_config("octo-base")["protocol"]).substeps == 167


def test_bad_protocols_fail_with_the_reason():
    with pytest.raises(ProtocolError, match="sim_freq 500 must be a multiple of control_freq 3"):
        Protocol(500, 3, 80)
    with pytest.raises(ProtocolError, match="max_episode_steps must be a positive integer"):
        Protocol(513, 3, 0)
    with pytest.raises(ProtocolError, match="unknown horizon; missing max_episode_steps"):
        Protocol.from_mapping({"sim_freq": 513, "control_freq": 3, "horizon": 80})
    with pytest.raises(ProtocolError, match="policy 'x' protocol: unknown horizon"):
        protocol.resolve({"horizon": 80}, source="policy 'x' protocol")
    assert protocol.resolve(None) == protocol.resolve() == protocol.default()  # nothing stated: the benchmark's
    assert protocol.resolve({"sim_freq": 501}, {"max_episode_steps": 5}) == Protocol(501, 3, 5)  # in turn


def test_a_config_with_a_bad_protocol_is_refused_on_load(tmp_path, monkeypatch):
    monkeypatch.setenv(POLICY_DIR_ENV, str(tmp_path))
    (tmp_path / "odd.yaml").write_text("name: odd\ndisplay_name: Odd\nadapter: scripted\ncheckpoint: null\n"
                                       "protocol: {control_freq: 4}\n")
    with pytest.raises(PolicyError, match="odd.yaml protocol: sim_freq 513 must be a multiple of control_freq 4"):
        load_policy_config("odd")


def test_a_protocol_override_replaces_only_the_values_it_states():
    policy = make_policy("scripted", protocol={"sim_freq": 501})
    assert policy.config["protocol"] == {"sim_freq": 501, "control_freq": 3, "max_episode_steps": 80}
    assert policy.describe()["protocol"] == policy.config["protocol"]
    with pytest.raises(PolicyError, match="protocol override: expected a mapping"):
        make_policy("scripted", protocol=501)


def test_the_run_resolves_the_protocol_once_and_max_steps_reaches_the_policy():
    from ood_bench.run.runner import RunConfig, resolve_policy, worker_spec

    octo = resolve_policy(RunConfig(policy="octo-base", suite="ood", episodes=[]))
    assert octo.protocol == Protocol(501, 3, 80)
    short = resolve_policy(RunConfig(policy="octo-base", suite="ood", episodes=[], max_steps=5))
    assert short.protocol == Protocol(501, 3, 5)
    assert short.config["protocol"] == short.protocol.as_dict()  # the policy is built with the run's horizon
    config = RunConfig(policy="scripted", suite="ood", episodes=[], max_steps=20)
    oracle = resolve_policy(config)
    built = worker_spec(config, oracle, "state_dict").build_policy()  # what every worker of the run builds
    assert built.episode_steps == 20 and oracle.protocol.max_episode_steps == 20  # the oracle plans for 20
