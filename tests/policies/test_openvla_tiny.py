"""The OpenVLA loading path for real, on a tiny custom-code model saved into a temporary folder.

The model (tiny_openvla/) has OpenVLA's interface: ``auto_map`` entries in its config,
``trust_remote_code`` loading, a processor taking (text, image), and ``predict_action`` that
unnormalises with BOUNDS_Q99 from ``norm_stats[unnorm_key]``. Its "network" is
normalized = clamp(W @ [mean R, mean G, mean B, 1], -1, 1), so the expected actions are
computed by hand below.
"""

import json

import numpy as np
import pytest

transformers = pytest.importorskip("transformers", reason="the OpenVLA loading test needs transformers")
torch = pytest.importorskip("torch")

from ood_bench.policies import PolicyError, PolicyUnavailable, make_policy  # noqa: E402
from ood_bench.policies.conversions import euler_xyz_to_axis_angle  # noqa: E402
from ood_bench.policies.openvla import OpenVLAPolicy  # noqa: E402

@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    from tiny_openvla.build import auto_model_class_name, build

    folder = build(tmp_path_factory.mktemp("tiny_openvla"))
    config = json.loads((folder / "config.json").read_text())
    assert set(config["auto_map"]) >= {"AutoConfig", auto_model_class_name()}
    assert (folder / "modeling_tinyvla.py").exists() and (folder / "configuration_tinyvla.py").exists()
    return folder


def _image(red, green):
    image = np.zeros((512, 640, 3), dtype=np.uint8)
    image[..., 0], image[..., 1] = red, green
    return image


def _observation(red, green, step):
    return {"rgb": _image(red, green), "instruction": "pick coke can", "step": step, "state": {}}


def _prompt_seen(policy):
    return bytes(policy.model.last_input_ids).decode("utf-8")


def test_tiny_openvla_loads_and_acts_with_expected_values(tiny_checkpoint):
    policy = make_policy("openvla", checkpoint=str(tiny_checkpoint))  # the shipped config, bfloat16 and all
    assert isinstance(policy, OpenVLAPolicy)
    policy.reset("pick coke can")

    rotation = euler_xyz_to_axis_angle(0.2, 0.0, 0.3)
    assert not np.allclose(rotation, [0.2, 0.0, 0.3])  # so the Euler conversion is visible

    first = policy.act(_observation(255, 0, 0))  # open = 1.0; first step: gripper 0
    assert first.shape == (7,) and first.dtype == np.float64 and np.all(np.isfinite(first))
    np.testing.assert_allclose(first, [0.05, -0.1, -0.15, *rotation, 0.0], atol=1e-6)

    second = policy.act(_observation(0, 255, 1))  # open 1 -> 0: rel = +1, sticky close
    np.testing.assert_allclose(second, [0.05, -0.1, 0.15, *rotation, 1.0], atol=1e-6)
    third = policy.act(_observation(0, 255, 2))  # still sticky
    assert third[6] == 1.0
    assert _prompt_seen(policy) == "pick coke can"  # SimplerEnv's raw prompt reaches the model


def test_tiny_openvla_template_prompt_and_describe(tiny_checkpoint):
    policy = make_policy("openvla", checkpoint=str(tiny_checkpoint), prompt_format="openvla_template", dtype="float32")
    policy.reset("Pick Coke Can")
    policy.act(_observation(10, 20, 0))
    assert _prompt_seen(policy) == "In: What action should the robot take to pick coke can?\nOut:"
    record = policy.describe()
    assert record["prompt_format"] == "openvla_template"
    assert record["checkpoint"] == str(tiny_checkpoint)
    assert record["dtype"] == "float32" and record["device"] == "cpu" and record["attn_implementation"] == "eager"
    assert record["unnorm_key"] == "fractal20220817_data"
    json.dumps(record)


def test_tiny_openvla_fork_shares_the_model_not_the_gripper(tiny_checkpoint):
    policy = make_policy("revla-ds-gradual", checkpoint=str(tiny_checkpoint), dtype="float32")
    policy.reset("pick coke can")
    policy.act(_observation(255, 0, 0))
    assert policy.act(_observation(0, 0, 1))[6] == 1.0  # sticky close under way
    twin = policy.fork()
    assert twin.model is policy.model
    twin.reset("pick coke can")
    assert twin.act(_observation(0, 0, 0))[6] == 0.0  # a fresh first step
    assert policy.act(_observation(0, 0, 2))[6] == 1.0  # the original is still sticky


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
    # the processor checks 224x224, so the test above proves the adapter resized the 640x512 frame
    policy = make_policy("openvla", checkpoint=str(tiny_checkpoint), image_size=[200, 200], dtype="float32")
    policy.reset("pick coke can")
    with pytest.raises(ValueError, match="224x224"):
        policy.act(_observation(0, 0, 0))

