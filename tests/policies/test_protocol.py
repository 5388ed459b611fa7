"""The published protocol in each policy config: values, checks, and what the runner reads from it."""

import pytest

from ood_bench.policies import PolicyError, list_policies, load_policy_config
from ood_bench.policies.protocol import Protocol, protocol_of
from ood_bench.policies.registry import POLICY_DIR_ENV


def test_every_policy_states_simpler_envs_protocol():
    for name in list_policies():
        protocol = protocol_of(load_policy_config(name))
        expected_sim_freq = 501 if name.startswith("octo") else 513  # SimplerEnv's scripts
        assert (protocol.sim_freq, protocol.control_freq, protocol.max_episode_steps) == (expected_sim_freq, 3, 80)
    assert protocol_of(load_policy_config("octo-base")).substeps == 167
    assert protocol_of(load_policy_config("openvla")).substeps == 171


def test_bad_protocols_fail_with_the_reason():
    with pytest.raises(PolicyError, match="multiple of control_freq"):
        Protocol(500, 3, 80)
    with pytest.raises(PolicyError, match="max_episode_steps must be a positive integer"):
        Protocol(513, 3, 0)
    with pytest.raises(PolicyError, match="unknown horizon; missing max_episode_steps"):
        Protocol.from_mapping({"sim_freq": 513, "control_freq": 3, "horizon": 80})
    with pytest.raises(PolicyError, match="has no protocol"):
        protocol_of({"name": "x"})


def test_a_config_with_a_bad_protocol_is_refused_on_load(tmp_path, monkeypatch):
    monkeypatch.setenv(POLICY_DIR_ENV, str(tmp_path))
    (tmp_path / "odd.yaml").write_text("name: odd\ndisplay_name: Odd\nadapter: scripted\ncheckpoint: null\n"
                                       "extra: null\nprotocol: {sim_freq: 513, control_freq: 4, max_episode_steps: 80}\n")
    with pytest.raises(PolicyError, match="odd.*multiple of control_freq"):
        load_policy_config("odd")


def test_the_runner_reads_the_protocol_and_max_steps_overrides_its_length():
    from ood_bench.runner import policy_protocol

    octo = load_policy_config("octo-base")
    assert policy_protocol(octo) == Protocol(501, 3, 80)
    assert policy_protocol(octo, max_steps=5) == Protocol(501, 3, 5)
    with pytest.raises(PolicyError, match="states no protocol.*same ood-bench version"):
        policy_protocol({"name": "remote://old-server:8765", "protocol": None})
