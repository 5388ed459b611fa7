"""The Policy protocol's defaults and the error hierarchy."""

import json

import numpy as np
import pytest
from policy_testkit import CountingPolicy, observation

from ood_bench.policies import PolicyConnectionError, PolicyError, PolicyTimeout, PolicyUnavailable, UnknownPolicy
from ood_bench.policies.base import observation_rgb


def test_error_hierarchy():
    for cls in (PolicyUnavailable, PolicyConnectionError, PolicyTimeout, UnknownPolicy):
        assert issubclass(cls, PolicyError)
    assert issubclass(UnknownPolicy, KeyError)
    assert str(UnknownPolicy("unknown policy 'x'")) == "unknown policy 'x'"  # not KeyError's repr


def test_act_batch_default_loops_over_act_in_order():
    policy = CountingPolicy()
    policy.reset("pick coke can")
    batch = policy.act_batch([observation(255, 0), observation(0, 1), observation(51, 2)])
    assert batch.shape == (3, 7)
    np.testing.assert_allclose(batch[:, 0], [1.0, 0.0, 0.2])
    np.testing.assert_allclose(batch[:, 1], [1, 2, 3])  # state carried from one to the next
    assert policy.act_batch([]).shape == (0, 7)


def test_act_follows_a_new_instruction_and_requires_one():
    policy = CountingPolicy()
    with pytest.raises(PolicyError, match="reset"):
        policy.act({"rgb": np.zeros((4, 4, 3), np.uint8)})
    policy.reset("pick coke can")
    policy.act(observation(0, 0))
    assert policy.act(observation(0, 1))[1] == 2
    assert policy.act(observation(0, 0, instruction="pick pear"))[1] == 1  # new instruction: reset


def test_describe_is_json_serialisable():
    policy = CountingPolicy({"name": "counting", "image_size": (224, 224), "scale": np.float32(2.0)})
    record = policy.describe()
    assert record["name"] == "counting"
    assert record["class"] == "policy_testkit:CountingPolicy"
    assert json.loads(json.dumps(record))["config"]["image_size"] == [224, 224]


def test_default_fork_builds_a_fresh_instance_from_the_same_config():
    policy = CountingPolicy({"gripper": -1.0})
    policy.reset("pick coke can")
    policy.act(observation(0, 0))
    twin = policy.fork()
    assert twin is not policy and twin.config == policy.config and twin.count == 0


def test_observation_rgb_is_checked():
    assert observation_rgb(observation(3, 0)).shape == (512, 640, 3)
    with pytest.raises(PolicyError, match="no 'rgb'"):
        observation_rgb({})
    with pytest.raises(PolicyError, match="uint8"):
        observation_rgb({"rgb": np.zeros((512, 640, 3), dtype=np.float32)})


def test_a_policy_says_whether_it_reads_the_image():
    from ood_bench.policies import make_policy
    from ood_bench.run.rollout import IMAGE_OBS_MODE, STATE_OBS_MODE, obs_mode_for

    scripted = make_policy("scripted")
    assert scripted.needs_image is False and scripted.describe()["needs_image"] is False
    assert CountingPolicy().needs_image is True and CountingPolicy().describe()["needs_image"] is True
    assert obs_mode_for(False) == STATE_OBS_MODE
    assert obs_mode_for(False, video=True) == obs_mode_for(True) == IMAGE_OBS_MODE
