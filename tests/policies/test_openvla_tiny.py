"""The OpenVLA loading path for real, on a tiny custom-code model saved into a temporary folder.

The model (tiny_openvla/) has OpenVLA's structure: ``auto_map`` entries in its config, ``trust_remote_code``
loading, a processor taking (text, image), image patches projected into a tiny Llama after <BOS>, and
``predict_action`` decoding 7 action tokens greedily and unnormalising them with BOUNDS_Q99 from
``norm_stats[unnorm_key]``. Its weights are random, so the expected actions are what the model returns when
called directly on SimplerEnv's inputs, post-processed as SimplerEnv does. The batched path (one greedy
decoding for many episodes' requests) must give the actions of the one-at-a-time path.
"""

import json

import numpy as np
import pytest

transformers = pytest.importorskip("transformers", reason="the OpenVLA loading test needs transformers")
torch = pytest.importorskip("torch")

from ood_bench.benchmark.rotations import euler_xyz_to_axis_angle  # noqa: E402
from ood_bench.policies import (  # noqa: E402
    PolicyError,
    PolicyUnavailable,
    conversions,  # noqa: E402
    make_policy,
)
from ood_bench.policies.adapters.openvla import OpenVLAPolicy  # noqa: E402
from ood_bench.policies.batching import act_together  # noqa: E402


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    from tiny_openvla.build import auto_model_class_name, build

    folder = build(tmp_path_factory.mktemp("tiny_openvla"))
    config = json.loads((folder / "config.json").read_text())
    assert set(config["auto_map"]) >= {"AutoConfig", auto_model_class_name()}
    assert (folder / "modeling_tinyvla.py").exists() and (folder / "configuration_tinyvla.py").exists()
    return folder


def _image(seed):
    """A frame with structure: smooth colour gradients that differ per seed."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:512, 0:640] / np.array([512.0, 640.0])[:, None, None]
    channels = [np.sin(rng.uniform(1, 6) * x + rng.uniform(1, 6) * y + rng.uniform(0, 6)) for _ in range(3)]
    return ((np.stack(channels, axis=-1) + 1) * 127.5).astype(np.uint8)


def _observation(seed, step, instruction="pick coke can"):
    return {"rgb": _image(seed), "instruction": instruction, "step": step, "state": {}}


def _prompt_seen(policy, row=0):
    from tiny_openvla.processing_tinyvla import decode

    return decode(policy.model.last_input_ids[row])


def _direct_raw(policy, frame, prompt):
    """The model through transformers' API alone: SimplerEnv's resize, the processor, predict_action."""
    import cv2
    from PIL import Image

    inputs = policy.processor(prompt, Image.fromarray(cv2.resize(frame, (224, 224), interpolation=cv2.INTER_AREA)))
    with torch.inference_mode():
        raw = policy.model.predict_action(**inputs.to("cpu", dtype=policy.dtype), unnorm_key="fractal20220817_data",
                                          do_sample=False)
    return np.asarray(raw, dtype=np.float64)


def test_tiny_openvla_loads_and_acts_as_the_model_called_directly(tiny_checkpoint):
    policy = make_policy("openvla", checkpoint=str(tiny_checkpoint))  # the shipped config, bfloat16 and all
    assert isinstance(policy, OpenVLAPolicy)
    policy.reset("pick coke can")
    gripper = conversions.StickyGripper(15)
    actions, expected = [], []
    for step in range(6):
        observation = _observation(step, step)
        actions.append(policy.act(observation))
        raw = _direct_raw(policy, observation["rgb"], "pick coke can")
        expected.append(conversions.assemble_action(raw[:3], euler_xyz_to_axis_angle(*raw[3:6]),
                                                    gripper.step(raw[6])))
    actions = np.stack(actions)
    assert actions.dtype == np.float64 and actions.shape == (6, 7) and np.all(np.isfinite(actions))
    np.testing.assert_allclose(actions, np.stack(expected), atol=1e-6)
    assert np.ptp(actions[:, :3], axis=0).max() > 0  # the image drives the actions
    assert _prompt_seen(policy) == "pick coke can"  # SimplerEnv's raw prompt reaches the model


def test_tiny_openvla_template_prompt_and_describe(tiny_checkpoint):
    policy = make_policy("openvla", checkpoint=str(tiny_checkpoint), prompt_format="openvla_template", dtype="float32")
    policy.reset("Pick Coke Can")
    policy.act(_observation(0, 0))
    assert _prompt_seen(policy) == "In: What action should the robot take to pick coke can?\nOut:"
    record = policy.describe()
    assert record["prompt_format"] == "openvla_template"
    assert record["checkpoint"] == str(tiny_checkpoint)
    assert record["dtype"] == "float32" and record["device"] == "cpu" and record["attn_implementation"] == "eager"
    assert record["unnorm_key"] == "fractal20220817_data"
    assert record["batched_decoding"].startswith("greedy")
    json.dumps(record)


def test_tiny_openvla_fork_shares_the_model_not_the_episode_state(tiny_checkpoint):
    policy = make_policy("revla-ds-gradual", checkpoint=str(tiny_checkpoint), dtype="float32")
    reference = policy.fork()
    for p in (policy, reference):
        p.reset("pick coke can")
    for step in range(3):
        np.testing.assert_array_equal(policy.act(_observation(step, step)), reference.act(_observation(step, step)))
    twin = policy.fork()
    assert twin.model is policy.model
    twin.reset("pick coke can")
    fresh = make_policy("revla-ds-gradual", checkpoint=str(tiny_checkpoint), dtype="float32")
    fresh.reset("pick coke can")
    np.testing.assert_array_equal(twin.act(_observation(9, 0)), fresh.act(_observation(9, 0)))  # a fresh episode
    np.testing.assert_array_equal(policy.act(_observation(3, 3)), reference.act(_observation(3, 3)))  # goes on


def test_batched_greedy_decoding_gives_the_one_at_a_time_actions(tiny_checkpoint):
    policy = make_policy("openvla", checkpoint=str(tiny_checkpoint), dtype="float32")
    instructions = ["pick coke can", "pick pear", "pick coke can", "pick tomato soup can", "pick pear"]
    batched, alone = [policy.fork() for _ in instructions], [policy.fork() for _ in instructions]
    for a, b, instruction in zip(batched, alone, instructions):
        a.reset(instruction)
        b.reset(instruction)
    rows = []
    for step in range(4):
        observations = [_observation(10 * i + step, step, text) for i, text in enumerate(instructions)]
        together = np.stack(act_together(batched, observations))
        one_by_one = np.stack([p.act(o) for p, o in zip(alone, observations)])
        np.testing.assert_allclose(together, one_by_one, atol=1e-5)
        rows.append(together)
    assert np.ptp(np.stack(rows)[:, :, :3], axis=(0, 1)).max() > 0
    # one multimodal pass for prompts of different lengths, each row its own prompt (padded after it)
    requests = [p.prepare(o) for p, o in zip(batched, observations)]
    policy.infer_batch(requests)
    assert len(policy.model.last_input_ids) == len(instructions)
    assert [_prompt_seen(policy, row) for row in range(len(instructions))] == instructions


def test_served_with_batching_each_client_gets_the_unbatched_actions(tiny_checkpoint):
    from policy_testkit import concurrent_episodes, running_server

    instructions = ["pick coke can", "pick pear", "pick coke can", "pick pear"]
    policy = make_policy("openvla", checkpoint=str(tiny_checkpoint), dtype="float32")
    results = {}
    for max_batch in (1, 4):
        with running_server(policy, max_batch=max_batch, max_wait_ms=2000) as server:
            results[max_batch], errors = concurrent_episodes(
                server.uri, instructions, steps=3, make_observation=lambda i, step, text: _observation(i + step, step, text))
            assert errors == {}
            sizes = server.batch_sizes
    assert sizes == {4: 3}  # all four clients' requests in one batch, every step
    for i in range(len(instructions)):
        np.testing.assert_allclose(results[4][i], results[1][i], atol=1e-5)


def test_unnorm_key_missing_from_checkpoint(tiny_checkpoint):
    with pytest.raises(PolicyError, match="bridge_orig.*available: fractal20220817_data"):
        make_policy("openvla", checkpoint=str(tiny_checkpoint), unnorm_key="bridge_orig", dtype="float32")


def test_missing_or_unreadable_checkpoint_is_unavailable(tmp_path):
    with pytest.raises(PolicyUnavailable, match="does not exist"):
        make_policy("openvla", checkpoint=str(tmp_path / "no" / "such" / "dir"))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(PolicyUnavailable, match="cannot load OpenVLA checkpoint") as info:
        make_policy("openvla", checkpoint=str(empty))
    assert "\n" not in str(info.value)
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text("{not json")
    (broken / "preprocessor_config.json").write_text("{not json")
    with pytest.raises(PolicyUnavailable, match="cannot load OpenVLA checkpoint"):
        make_policy("openvla", checkpoint=str(broken))


def test_wrong_image_size_would_be_refused_by_the_processor(tiny_checkpoint):
    # the processor checks 224x224, so the tests above prove the adapter resized the 640x512 frame
    policy = make_policy("openvla", checkpoint=str(tiny_checkpoint), image_size=[200, 200], dtype="float32")
    policy.reset("pick coke can")
    with pytest.raises(ValueError, match="224x224"):
        policy.act(_observation(0, 0))
