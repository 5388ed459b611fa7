"""The scripted oracle's config: its tunables come from policies/scripted.yaml and bad ones are refused (pure numpy)."""

import pytest

from ood_bench.policies import make_policy
from ood_bench.policies.base import PolicyError


def test_the_oracle_predicts_termination_only_once_it_has_held_the_target():
    policy = make_policy("scripted")
    assert policy.settings.terminate_after_hold_steps == 3  # policies/scripted.yaml
    policy.terminate = True  # as at the end of an episode it solved
    policy.reset("pick pear")
    assert not policy.should_terminate()  # the next episode does not start terminated
    assert make_policy("scripted", terminate_after_hold_steps=None).settings.terminate_after_hold_steps is None


@pytest.mark.parametrize("key, value, message", [
    ("terminate_after_hold_steps", -1, "terminate_after_hold_steps must be >= 0 or null"),
    ("yaw_axis", "sideways", "yaw_axis must be one of 'tool', 'base'"),
    ("turn_sign", "?", "turn_sign must be"),
])
def test_a_bad_tunable_is_refused_with_its_name(key, value, message):
    with pytest.raises(PolicyError, match=message):
        make_policy("scripted", **{key: value})
