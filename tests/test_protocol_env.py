"""The runner's env follows the policy's protocol: Octo's 501 Hz physics, 3 Hz control."""

import pytest

from ood_bench import suites
from ood_bench.policies import make_policy
from ood_bench.policies.protocol import Protocol


@pytest.mark.slow
def test_env_at_octos_501_hz_runs_a_scripted_episode():
    from ood_bench.runner import make_env, rollout

    env = make_env(Protocol(501, 3, 80))
    try:
        assert (env.sim_freq, env.control_freq) == (501, 3)
        assert env.sim_timestep == pytest.approx(1 / 501) and env.control_timestep == pytest.approx(1 / 3)
        outcome = rollout(env, make_policy("scripted"), suites.find_episode("single/pear/004"), max_steps=80)
    finally:
        env.close()
    assert outcome["error"] == "" and outcome["success"]  # the scene and controller work at 501 Hz too
