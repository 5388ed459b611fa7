"""The RT-1-X loading path for real: a tiny TF policy with RT-1-X's SavedModel signature (tiny_rt1.py).

Saved with tf-agents' PolicySaver and loaded by the adapter as SimplerEnv loads RT-1-X
(``SavedModelPyTFEagerPolicy`` with ``policy_specs.pbtxt``), with a tiny TF language encoder loaded by
``tensorflow_hub.load`` in place of the Universal Sentence Encoder. Runs where TF and tf-agents are
installed (.venv-rt1; test_policy_envs.py runs it there).
"""

import numpy as np
import pytest

pytest.importorskip("tensorflow")
pytest.importorskip("tf_agents")
pytest.importorskip("tensorflow_hub")

import tiny_rt1  # noqa: E402

from ood_bench.policies import PolicyUnavailable, make_policy  # noqa: E402
from ood_bench.policies.adapters.rt1x import RT1XPolicy  # noqa: E402


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return tiny_rt1.build(tmp_path_factory.mktemp("tiny_rt1"))


def _observation(rgb, step):
    return {"rgb": np.full((512, 640, 3), rgb, dtype=np.uint8), "instruction": "pick coke can", "step": step}


def _policy(tiny, **overrides):
    policy_dir, encoder_dir = tiny
    return make_policy("rt-1-x", checkpoint=str(policy_dir), **{"language_encoder": str(encoder_dir), **overrides})


def test_tiny_rt1_loads_and_acts_with_expected_values(tiny):
    policy = _policy(tiny)
    assert isinstance(policy, RT1XPolicy)
    policy.reset("pick coke can")
    embedding_1 = len("pick coke can") / 100.0  # the tiny encoder's dimension 1
    r, g, b = 200 / 255, 100 / 255, 50 / 255  # TF's float32 mean over 82k pixels: ~1e-4 off
    for t in range(12):
        action = policy.act(_observation((200, 100, 50), t))
        gripper = float(np.float32(np.clip(0.1 * (t - 10), -1, 1)))
        rotation = np.array([0.1 * (g - 0.5), -0.1 * (b - 0.5), 0.5 * embedding_1])
        np.testing.assert_allclose(action[:3], [0.2 * (r - 0.5), 0.0, 0.002 * t], atol=5e-4)  # t: the policy state
        np.testing.assert_allclose(action[3:6], rotation, atol=5e-4)  # a rotation vector, passed as is
        assert action[6] == pytest.approx(0.0 if abs(gripper) < 1e-2 else gripper, abs=1e-6)  # 1e-2 dead band
        assert not policy.should_terminate()
    record = policy.describe()
    assert record["protocol"] == {"sim_freq": 513, "control_freq": 3, "max_episode_steps": 80}
    assert record["language_encoder"] == str(tiny[1])


def test_reset_restarts_the_policy_state_and_fork_keeps_its_own(tiny):
    policy = _policy(tiny)
    policy.reset("pick coke can")
    for t in range(3):
        policy.act(_observation(0, t))
    twin = policy.fork()
    twin.reset("pick coke can")
    assert twin.act(_observation(0, 0))[2] == pytest.approx(0.0)  # a fresh state: t = 0
    assert policy.act(_observation(0, 3))[2] == pytest.approx(0.006)  # the original goes on: t = 3
    policy.reset("pick coke can")
    assert policy.act(_observation(0, 0))[2] == pytest.approx(0.0)


def test_terminate_episode_ends_the_episode(tmp_path):
    policy_dir, encoder_dir = tiny_rt1.build(tmp_path, terminate_at=2)
    policy = make_policy("rt-1-x", checkpoint=str(policy_dir), language_encoder=str(encoder_dir))
    policy.reset("pick coke can")
    flags = []
    for t in range(3):
        policy.act(_observation(0, t))
        flags.append(policy.should_terminate())
    assert flags == [False, False, True]


def test_missing_language_encoder_is_unavailable_with_one_line(tiny, tmp_path):
    with pytest.raises(PolicyUnavailable, match="language encoder") as info:
        _policy(tiny, language_encoder=str(tmp_path / "no-encoder"))
    assert "\n" not in str(info.value)


def test_one_batched_policy_call_gives_each_episode_its_own_actions_and_state(tiny):
    """Four episodes at different steps (their policy states differ: the tiny model's action depends on the
    step count it keeps there), with different prompts and frames, in one batched call: the actions of each
    episode run alone, step after step."""
    from ood_bench.policies.batching import act_together

    policy = _policy(tiny)
    instructions = ["pick coke can", "pick pear", "pick coke can", "pick tomato soup can"]
    batched, alone = [policy.fork() for _ in instructions], [policy.fork() for _ in instructions]
    for i, (a, b, text) in enumerate(zip(batched, alone, instructions)):
        a.reset(text)
        b.reset(text)
        for t in range(i):  # a head start of i steps
            obs = {**_observation((20 * i, 0, 0), t), "instruction": text}
            a.act(obs)
            b.act(obs)
    for t in range(3):
        observations = [{**_observation((50 * i + 10 * t, 100, 30 * i), t + i), "instruction": text}
                        for i, text in enumerate(instructions)]
        together = np.stack(act_together(batched, observations))
        np.testing.assert_allclose(together, np.stack([p.act(o) for p, o in zip(alone, observations)]), atol=1e-6)
        np.testing.assert_allclose(together[:, 2], 0.002 * (t + np.arange(4)), atol=1e-6)  # each its own step count
