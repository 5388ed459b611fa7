"""The runner's env follows the policy's protocol: Octo's 501 Hz physics, 3 Hz control."""

import pytest

from ood_bench.benchmark import protocol, suites
from ood_bench.policies import load_policy_config, make_policy


@pytest.mark.slow
def test_env_at_octos_501_hz_runs_a_scripted_episode():
    from ood_bench.run.rollout import make_env, rollout

    env = make_env(protocol.resolve(load_policy_config("octo-base")["protocol"]))
    try:
        assert (env.sim_freq, env.control_freq) == (501, 3)
        assert env.sim_timestep == pytest.approx(1 / 501) and env.control_timestep == pytest.approx(1 / 3)
        outcome = rollout(env, make_policy("scripted"), suites.find_episode("single/pear/004"))
    finally:
        env.close()
    assert outcome["error"] == "" and outcome["success"]  # the scene and controller work at 501 Hz too
