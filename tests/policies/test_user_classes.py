"""A policy class of the user's, in a file outside the repository or an installed module, becomes a policy: its
name, settings, protocol and source (file, sha256) in its config; SimplerEnv's inference interface wrapped exactly
as SimplerEnv's evaluator drives it; a class that breaks its interface raising ``PolicyContractError``; served
through ``ood-bench serve`` as itself. No simulator here (tests/test_byo_policy.py runs one)."""

from __future__ import annotations

import hashlib
import importlib
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from byo_files import BROKEN, NATIVE_TOY, SIMPLER_TOY, write
from policy_testkit import observation, running_server

from ood_bench.policies import PolicyError, make_policy
from ood_bench.policies.base import PolicyContractError
from ood_bench.policies.registry import POLICY_DIR_ENV, build_policy, load_policy_config, resolve_config
from ood_bench.policies.serving.client import RemotePolicy
from ood_bench.policies.simpler_style import SimplerStylePolicy, action_from_dict


@pytest.fixture
def toy(tmp_path):
    return write(tmp_path / "elsewhere", SIMPLER_TOY)


def _one_line(error) -> str:
    text = str(error.value)
    assert "\n" not in text and text
    return text


def _expected(mean_rgb, t, gain=0.05, terminate_at=3):
    """The toy's action, concatenated as SimplerEnv's evaluator concatenates it."""
    mean = np.asarray(mean_rgb) / 255.0
    return np.concatenate([gain * (mean - 0.5), [0, 0, gain * (mean[0] - mean[2])], [1.0 if t > 1 else -1.0]]), \
        t >= terminate_at


def test_a_simpler_style_class_in_a_file_runs_as_simpler_env_drives_it(toy):
    policy = make_policy(f"{toy}:ToyVLA")
    assert isinstance(policy, SimplerStylePolicy)
    config = policy.config
    assert (config["name"], config["display_name"]) == ("toy-vla", "Toy VLA")
    assert config["source"] == {"spec": f"{toy.resolve()}:ToyVLA", "file": str(toy.resolve()),
                                "sha256": hashlib.sha256(toy.read_bytes()).hexdigest(), "class": "ToyVLA"}
    assert {k: config[k] for k in ("gain", "terminate_at", "saved_model_path")} == dict(
        gain=0.05, terminate_at=3, saved_model_path="toy/none")  # its constructor's arguments are its settings
    assert config["protocol"] == {"sim_freq": 513, "control_freq": 3, "max_episode_steps": 80}
    policy.reset("pick pear")
    assert policy.model.task_description == "pick pear"
    for t in (1, 2, 3):
        obs = observation(red=60 * t, step=t - 1, instruction="pick pear")
        action = policy.act(obs)
        expected, terminate = _expected(obs["rgb"].reshape(-1, 3).mean(axis=0), t)
        np.testing.assert_array_equal(action, expected)
        assert action.dtype == np.float64 and action.shape == (7,)
        assert policy.should_terminate() is terminate
    policy.reset("pick pear")  # a new episode: the model's own reset, termination cleared
    assert not policy.should_terminate() and policy.model.t == 0
    assert policy.describe()["wraps"].endswith(":ToyVLA") and policy.describe()["interface"] == "simpler_env"


def test_settings_names_and_checkpoint(toy, tmp_path):
    spec = f"{toy}:ToyVLA"
    policy = make_policy(spec, gain=0.5, terminate_at=1)
    assert (policy.model.gain, policy.model.terminate_at) == (0.5, 1)
    with pytest.raises(PolicyError, match="no setting") as error:
        make_policy(spec, gian=0.5)
    _one_line(error)
    with pytest.raises(PolicyError, match="takes no checkpoint argument"):
        make_policy(spec, checkpoint="/ckpt")
    renamed = resolve_config(spec, name="toy-vla-ft3")
    assert (renamed["name"], renamed["display_name"]) == ("toy-vla-ft3", "toy-vla-ft3")
    with pytest.raises(PolicyError, match="use letters"):
        resolve_config(spec, name="a/b")
    with pytest.raises(PolicyError, match="taken by .*openvla.yaml"):  # a user's class never takes a paper row
        resolve_config(spec, name="openvla")
    with pytest.raises(PolicyError, match="--name names a policy class"):
        resolve_config("scripted", name="other")
    for policy in (spec, "scripted"):  # what keys its records is not a setting
        with pytest.raises(PolicyError, match="--set name: not a setting"):
            resolve_config(policy, overrides={"name": "other"})


def test_a_required_constructor_argument_must_be_set(tmp_path):
    spec = f"{write(tmp_path, BROKEN)}:NeedsPath"
    with pytest.raises(PolicyError, match=r"NeedsPath\(\) needs saved_model_path: --set saved_model_path=VALUE"):
        resolve_config(spec)
    policy = make_policy(spec, saved_model_path="/weights")
    assert policy.model.saved_model_path == "/weights" and policy.config["name"] == "NeedsPath"


def test_a_native_policy_class_with_settings_and_a_protocol(tmp_path):
    spec = f"{write(tmp_path, NATIVE_TOY)}:Nudge"
    config = resolve_config(spec, overrides={"dx": 0.02})
    assert (config["name"], config["display_name"], config["dx"]) == ("nudge", "nudge", 0.02)
    assert config["protocol"]["sim_freq"] == 501  # the class's deviation, then --set protocol=... on top
    assert resolve_config(spec, overrides={"protocol": {"sim_freq": 513}})["protocol"]["sim_freq"] == 513
    policy = build_policy(config)
    assert type(policy).__name__ == "Nudge" and policy.act({})[0] == 0.02


def test_a_module_class_and_a_yaml_naming_a_file(toy, tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(toy.parent))
    importlib.invalidate_caches()
    policy = make_policy("my_policy:ToyVLA")
    assert policy.config["source"]["file"] == str(toy.resolve()) and policy.config["adapter"] == "my_policy:ToyVLA"
    sys.modules.pop("my_policy", None)
    folder = tmp_path / "policies"
    folder.mkdir()
    (folder / "my-vla.yaml").write_text("name: my-vla\ndisplay_name: My VLA\nadapter: ../elsewhere/my_policy.py:ToyVLA\n"
                                        "checkpoint: null\ngain: 0.1\nprotocol: {max_episode_steps: 60}\n")
    monkeypatch.setenv(POLICY_DIR_ENV, str(folder))
    config = load_policy_config("my-vla")  # the file relative to the YAML's folder
    assert config["adapter"] == f"{toy.resolve()}:ToyVLA" and config["source"]["sha256"]
    policy = make_policy("my-vla")
    assert (policy.model.gain, policy.config["display_name"], policy.config["protocol"]["max_episode_steps"]) == (
        0.1, "My VLA", 60)


@pytest.mark.parametrize("spec, message", [
    ("{dir}/nowhere.py:ToyVLA", "no policy file .*nowhere.py"),
    ("{toy}:ToyVlA", "defines no 'ToyVlA' .its classes: ToyVLA"),
    ("{toy}:np", "is a module, not a class"),
    ("{broken}:NeitherStepNorAct", "not a Policy subclass and has no step"),
    ("{raising}:Anything", "cannot import .*ModuleNotFoundError: No module named 'a_framework_not_here'.*serve"),
    ("no_such_module_anywhere:Cls", "no module named 'no_such_module_anywhere'"),
])
def test_a_wrong_class_path_is_one_line(spec, message, toy, tmp_path):
    broken = write(tmp_path, BROKEN, "broken.py")
    raising = write(tmp_path, "import a_framework_not_here\n", "raising.py")
    spec = spec.format(dir=tmp_path, toy=toy, broken=broken, raising=raising)
    with pytest.raises(PolicyError, match=message) as error:
        make_policy(spec)
    _one_line(error)


def test_a_class_with_act_must_be_a_whole_policy_that_builds(tmp_path):
    path = write(tmp_path, "class Act:\n    def reset(self, x): pass\n    def act(self, o): return [0] * 7\n", "act.py")
    with pytest.raises(PolicyError, match="has act.. but is not a Policy subclass"):
        make_policy(f"{path}:Act")
    half = write(tmp_path, "from ood_bench.policies import Policy\n\nclass Half(Policy):\n    def reset(self, x): pass\n",
                 "half.py")
    with pytest.raises(PolicyError, match="Half does not define act"):
        make_policy(f"{half}:Half")
    failing = write(tmp_path, NATIVE_TOY.replace("    def reset", "    def __init__(self, config=None):\n"
                                                 "        raise OSError('no weights at /ckpt')\n\n    def reset"), "f.py")
    with pytest.raises(PolicyError, match="building it failed: OSError: no weights at /ckpt") as error:
        make_policy(f"{failing}:Nudge")
    _one_line(error)


@pytest.mark.parametrize("action, message", [
    ({"rot_axangle": np.zeros(3), "gripper": np.zeros(1), "terminate_episode": np.zeros(1)}, "without 'world_vector'"),
    ({"world_vector": np.zeros(2), "rot_axangle": np.zeros(3), "gripper": np.zeros(1), "terminate_episode": [0]},
     r"world_vector of shape \(2,\), expected \(3,\)"),
    ({"world_vector": np.zeros(3), "rot_axangle": np.zeros(3), "gripper": np.zeros(1)}, "without 'terminate_episode'"),
    ({"world_vector": "up", "rot_axangle": np.zeros(3), "gripper": [0], "terminate_episode": [0]}, "non-numeric"),
    (np.zeros(7), "not SimplerEnv's dict"),
])
def test_a_malformed_action_dict_breaks_the_contract(action, message, tmp_path):
    text = "import numpy as np\nACTION = None\n\nclass Model:\n    def reset(self, t): pass\n" \
           "    def step(self, image, t=None): return None, ACTION\n"
    path = write(tmp_path, text, "model.py")
    policy = make_policy(f"{path}:Model")
    sys.modules[policy.model_class.__module__].ACTION = action
    policy.reset("pick pear")
    with pytest.raises(PolicyContractError, match=message) as error:
        policy.act(observation(0, 0, "pick pear"))
    _one_line(error)


def test_step_must_return_raw_action_and_action_and_the_image_shape_is_checked(tmp_path):
    path = write(tmp_path, "class Model:\n    def reset(self, t): pass\n    def step(self, image, t=None): return {}\n",
                 "model.py")
    policy = make_policy(f"{path}:Model")
    policy.reset("pick pear")
    with pytest.raises(PolicyContractError, match=r"Model.step must return \(raw_action, action\)"):
        policy.act(observation(0, 0, "pick pear"))
    wants = make_policy(f"{write(tmp_path, BROKEN, 'broken.py')}:WantsOtherImages")
    wants.reset("pick pear")
    with pytest.raises(PolicyContractError, match=r"takes images of shape \(480, 640, 3\).*SimplerEnv's \(512, 640, 3\)"):
        wants.act(observation(0, 0, "pick pear"))


def test_the_conversion_is_simpler_envs_concatenation():
    action = {"world_vector": np.array([0.1, -0.2, 0.3]), "rot_axangle": np.array([0.0, 0.5, -0.5]),
              "gripper": np.array([1.0]), "terminate_episode": np.array([0.0])}
    np.testing.assert_array_equal(action_from_dict(action), np.concatenate(
        [action["world_vector"], action["rot_axangle"], action["gripper"]]))


def test_a_changed_file_is_not_built_for_a_run_that_recorded_the_old_one(toy):
    config = resolve_config(f"{toy}:ToyVLA")
    toy.write_text(toy.read_text() + "\n# tuned\n")
    with pytest.raises(PolicyError, match="changed since this policy's config was made") as error:
        build_policy(config)
    _one_line(error)


def test_forks_share_instances_one_at_a_time(toy):
    prototype = make_policy(f"{toy}:ToyVLA")
    own = prototype.model
    first = prototype.fork()
    assert first.model is own  # the server's prototype never acts: its instance serves the first client
    first.close()
    second, third = prototype.fork(), prototype.fork()  # two at once: two instances
    assert second.model is own and third.model is not own
    second.reset("pick pear")
    third.reset("pick coke can")
    second.act(observation(0, 0, "pick pear"))
    assert (second.model.t, third.model.t) == (1, 0)
    second.close()
    third.close()
    prototype.close()


def test_served_it_is_itself_and_a_broken_contract_crosses_the_wire(toy, tmp_path):
    policy = make_policy(f"{toy}:ToyVLA", policy_name="toy-served")
    with running_server(policy) as server:
        remote = RemotePolicy(server.uri)
        about = remote.describe()
        assert (about["name"], about["display_name"]) == ("toy-served", "toy-served")
        assert about["config"]["source"]["sha256"] == hashlib.sha256(toy.read_bytes()).hexdigest()
        assert about["needs_image"] is True
        local = make_policy(f"{toy}:ToyVLA")
        for policy_ in (remote, local):
            policy_.reset("pick pear")
        for t in range(3):
            obs = observation(50 * t, t, "pick pear")
            np.testing.assert_array_equal(remote.act(obs), local.act(obs))
            assert remote.should_terminate() == local.should_terminate()
        remote.close()
    broken = make_policy(f"{write(tmp_path, BROKEN, 'broken.py')}:NoWorldVector")
    with running_server(broken) as server:
        remote = RemotePolicy(server.uri)
        remote.reset("pick pear")
        with pytest.raises(PolicyContractError, match="without 'world_vector'"):
            remote.act(observation(0, 0, "pick pear"))
        remote.close()


def test_the_example_files_of_the_docs_page_are_policies(tmp_path):
    """docs/byo-policy.md's complete example files, as a user would save them, load and act."""
    page = (Path(__file__).resolve().parents[2] / "docs" / "byo-policy.md").read_text()
    files = dict(re.findall(r'```python title="(\w+\.py)"\n(.*?)```', page, re.S))
    assert set(files) == {"my_vla.py", "my_policy.py"}
    for file_name, class_name, name in (("my_vla.py", "MyVLAInference", "my-vla"), ("my_policy.py", "MyPolicy", "my-policy")):
        policy = make_policy(f"{write(tmp_path / 'user', files[file_name], file_name)}:{class_name}")
        assert policy.config["name"] == name
        policy.reset("pick pear")
        action = policy.act(observation(30, 0, "pick pear"))
        assert action.shape == (7,) and action.dtype == np.float64 and not policy.should_terminate()
