"""The Octo adapter against a stand-in of octo 1.0's OctoModel (octo_standin.py; Octo cannot be installed here).

The stand-in enforces octo 1.0's inference API (``observations["pad_mask"]``, ``create_tasks``,
``sample_actions(..., rng=...)``, dataset statistics); its "network" is arithmetic, so the expected actions
are computed by hand. jax is real: the PRNG keys are jax's.
"""

import sys
import types

import numpy as np
import pytest

jax = pytest.importorskip("jax", reason="the Octo adapter needs jax")

import octo_standin  # noqa: E402

from ood_bench.benchmark.rotations import euler_xyz_to_axis_angle  # noqa: E402
from ood_bench.policies import PolicyError, PolicyUnavailable, make_policy  # noqa: E402
from ood_bench.policies import conversions as c  # noqa: E402
from ood_bench.policies.adapters.octo import OctoPolicy  # noqa: E402

SHORT = {"sim_freq": 501, "control_freq": 3, "max_episode_steps": 3}  # 3-step episodes keep the PRNG tests short


def _install(monkeypatch, model_class):
    """Make ``import octo.model.octo_model`` give the stand-in."""
    package, model = types.ModuleType("octo"), types.ModuleType("octo.model")
    module = types.ModuleType("octo.model.octo_model")
    module.OctoModel = model_class
    package.model, model.octo_model = model, module
    for name, value in (("octo", package), ("octo.model", model), ("octo.model.octo_model", module)):
        monkeypatch.setitem(sys.modules, name, value)


@pytest.fixture
def octo_1_0(monkeypatch, tmp_path):
    _install(monkeypatch, octo_standin.OctoModel)
    return octo_standin.write_checkpoint(tmp_path / "octo-base")


def _observation(red, step, episode_index=None, green=128, blue=64):
    rgb = np.zeros((512, 640, 3), dtype=np.uint8)
    rgb[...] = (red, green, blue)
    obs = {"rgb": rgb, "instruction": "pick coke can", "step": step}
    if episode_index is not None:
        obs["episode_index"] = episode_index
    return obs


def _episode(policy, reds, episode_index=None):
    policy.reset("pick coke can")
    return np.stack([policy.act(_observation(red, step, episode_index)) for step, red in enumerate(reds)])


def test_first_action_is_the_stand_ins_chunk_unnormalised(octo_1_0):
    policy = make_policy("octo-base", checkpoint=str(octo_1_0))
    assert isinstance(policy, OctoPolicy)
    action = _episode(policy, [255])[0]
    key = jax.random.PRNGKey(0)
    for _ in range(5):  # SimplerEnv's 5 pre-splits, then one split per step
        key, _ = jax.random.split(key)
    _, step_key = jax.random.split(key)
    noise = np.asarray(jax.random.normal(step_key, (4, 7)), dtype=np.float64)[0]
    normalized = np.array([1.0, 128 / 255 - 0.5, 64 / 255, 0.0, -0.1, 0.2, 0.0]) + 0.01 * noise
    raw = normalized * np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 1.0]) + np.array([0.01, -0.02, 0.03, 0, 0.05, -0.05, 0])
    expected = np.concatenate([raw[:3], euler_xyz_to_axis_angle(*raw[3:6]), [0.0]])  # first step: gripper 0
    np.testing.assert_allclose(action, expected, atol=1e-4)  # the stand-in's colour mean of the Lanczos frame
    record = policy.describe()
    assert record["protocol"]["sim_freq"] == 501 and record["rng"] == "simpler_process"
    assert record["octo_api"].startswith("octo 1.0")
    expected_backend = "tensorflow" if c.lanczos_backend() == "tensorflow" else "pillow"
    assert record["resize_backend"] == c.LANCZOS_DESCRIPTIONS[expected_backend]


def test_history_and_sticky_gripper_follow_simpler_env(octo_1_0):
    # ensemble 1 executes each chunk's first action: open = 1 - R jumps 0 -> 1 when the frames turn black
    policy = make_policy("octo-base", checkpoint=str(octo_1_0), rng="per_episode", ensemble=1)
    policy.reset("pick coke can")
    gripper = []
    for step, red in enumerate([255, 255, 0, 0, 0, 255]):
        gripper.append(policy.act(_observation(red, step))[6])
        assert policy.model.last_window == min(step + 1, 2)  # a 2-frame history, not pre-filled
    assert abs(gripper[0]) == 0.0 and abs(gripper[1]) < 0.05  # first step 0, then previous - current
    assert gripper[2] == pytest.approx(-1.0, abs=0.05)  # relative command -1: open (SimplerEnv's sign)
    assert gripper[3:] == [gripper[2]] * 3  # sticky: repeated while the model goes on (even back to closed)


def test_ensemble_averages_the_last_four_chunks(octo_1_0):
    single = make_policy("octo-base", checkpoint=str(octo_1_0), rng="per_episode", ensemble=1)
    ensembled = make_policy("octo-base", checkpoint=str(octo_1_0), rng="per_episode")
    reds = [255, 0, 0, 0, 0]
    x_single = _episode(single, reds)[:, 0]
    x_ensembled = _episode(ensembled, reds)[:, 0]
    # x = R * std + mean (+ noise): the ensemble reaches the black frames' value over 4 steps, not at once
    assert x_single[1] == pytest.approx(0.01, abs=0.01)
    assert x_ensembled[1] == pytest.approx(0.01 + 0.1 / 2, abs=0.01)
    assert x_ensembled[3] == pytest.approx(0.01 + 0.1 / 4, abs=0.01)
    assert x_ensembled[4] == pytest.approx(0.01, abs=0.01)


def test_rng_simpler_process_gives_each_episode_its_place_in_simpler_envs_loop(octo_1_0):
    reds = [200, 100, 50]
    sequential = make_policy("octo-base", checkpoint=str(octo_1_0), protocol=SHORT)
    carried = [_episode(sequential, reds) for _ in range(3)]  # SimplerEnv: one key, never reset
    assert not np.allclose(carried[0], carried[1])  # the noise moves on from episode to episode
    shuffled = make_policy("octo-base", checkpoint=str(octo_1_0), protocol=SHORT)
    for index in (2, 0, 1):  # any order, as workers and resumed runs give
        np.testing.assert_array_equal(_episode(shuffled, reds, episode_index=index), carried[index])
    twin = shuffled.fork()  # a fork (one per served connection) starts its own process-like key chain
    np.testing.assert_array_equal(_episode(twin, reds, episode_index=1), carried[1])


def test_rng_per_episode_starts_every_episode_from_the_same_key(octo_1_0):
    policy = make_policy("octo-base", checkpoint=str(octo_1_0), rng="per_episode", protocol=SHORT)
    first = _episode(policy, [200, 100, 50], episode_index=0)
    np.testing.assert_array_equal(_episode(policy, [200, 100, 50], episode_index=7), first)
    with pytest.raises(PolicyError, match="rng must be one of"):
        make_policy("octo-base", checkpoint=str(octo_1_0), rng="per_process")


def test_an_octo_1_5_api_is_refused_with_one_line(monkeypatch, tmp_path):
    _install(monkeypatch, octo_standin.Octo15Model)
    checkpoint = octo_standin.write_checkpoint(tmp_path / "octo-base-1.5", pad_mask_key="timestep_pad_mask")
    with pytest.raises(PolicyUnavailable) as info:
        make_policy("octo-base", checkpoint=str(checkpoint))
    message = str(info.value)
    assert "octo 1.5" in message and "timestep_pad_mask" in message and "setup_policy_env.sh octo" in message
    assert "\n" not in message


def test_an_octo_1_5_checkpoint_is_refused_under_octo_1_0(monkeypatch, tmp_path):
    _install(monkeypatch, octo_standin.OctoModel)
    checkpoint = octo_standin.write_checkpoint(tmp_path / "octo-base-1.5", pad_mask_key="timestep_pad_mask")
    with pytest.raises(PolicyUnavailable, match="not an octo 1.0 checkpoint.*timestep_pad_mask"):
        make_policy("octo-base", checkpoint=str(checkpoint))


def test_the_stand_in_enforces_octo_1_0s_pad_mask(octo_1_0):
    # what the adapter sent before: octo 1.5's key fails at the first step with octo 1.0's KeyError
    model = octo_standin.OctoModel.load_pretrained(str(octo_1_0))
    tasks = model.create_tasks(texts=["pick coke can"])
    images = np.zeros((1, 1, 256, 256, 3), dtype=np.uint8)
    with pytest.raises(KeyError, match="pad_mask"):
        model.sample_actions({"image_primary": images, "timestep_pad_mask": np.ones((1, 1))}, tasks,
                             rng=jax.random.PRNGKey(0))
    with pytest.raises(AssertionError, match="example batch"):
        model.sample_actions({"image_primary": np.zeros((1, 1, 224, 224, 3), np.uint8), "pad_mask": np.ones((1, 1))},
                             tasks, rng=jax.random.PRNGKey(0))


def test_unknown_unnorm_key_lists_the_checkpoints(octo_1_0):
    with pytest.raises(PolicyError, match="bridge_orig.*available: bridge_dataset, fractal20220817_data"):
        make_policy("octo-base", checkpoint=str(octo_1_0), unnorm_key="bridge_orig")


def test_batched_sample_actions_gives_every_episode_its_own_actions(octo_1_0):
    """One vmapped sample_actions for four episodes at different places of SimplerEnv's loop (their own PRNG
    keys), each with its own history, ensembler and gripper: the actions of each episode run alone."""
    from ood_bench.policies.batching import act_together

    policy = make_policy("octo-base", checkpoint=str(octo_1_0))
    batched, alone = [policy.fork() for _ in range(4)], [policy.fork() for _ in range(4)]
    for p in batched + alone:
        p.reset("pick coke can")
    rows = []
    for step in range(6):
        observations = [_observation((60 * i + 40 * step) % 256, step, episode_index=i, green=30 * i) for i in range(4)]
        together = np.stack(act_together(batched, observations))
        np.testing.assert_allclose(together, np.stack([p.act(o) for p, o in zip(alone, observations)]), atol=1e-6)
        rows.append(together)
    rows = np.stack(rows)
    assert np.ptp(rows[:, :, 0], axis=1).min() > 0  # the episodes differ from each other at every step
