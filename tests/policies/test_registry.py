"""Named policies: every config loads and validates; names, overrides and errors."""

import pytest

from ood_bench.policies import PolicyError, UnknownPolicy, list_policies, load_policy_config, make_policy
from ood_bench.policies.registry import ADAPTERS, POLICY_DIR_ENV, adapter_class, policy_dir
from ood_bench.policies.settings import settings_from_config

EXPECTED = {
    "scripted": (None, "scripted"),
    "rt-1-x": ("RT1-X", "rt1x"),
    "octo-base": ("Octo", "octo"),
    "octo-small": (None, "octo"),
    "openvla": ("OpenVLA", "openvla"),
    "openvla-fractal": ("OpenVLA-fractal", "openvla"),
    "revla-d-flip": ("ReVLA (D flip)", "openvla"),
    "revla-ds-flip": ("ReVLA (DS flip)", "openvla"),
    "revla-d-gradual": ("ReVLA (D gradual)", "openvla"),
    "revla-ds-gradual": ("ReVLA (DS gradual)", "openvla"),
}

CHECKPOINTS = {
    "rt-1-x": "rt_1_x_tf_trained_for_002272480_step",
    "octo-base": "rail-berkeley/octo-base",
    "octo-small": "rail-berkeley/octo-small",
    "openvla": "openvla/openvla-7b",
    "openvla-fractal": "Sombit/orig_fractal",
    "revla-d-flip": "Sombit/openvla_flip_dino",
    "revla-ds-flip": "Sombit/flip_dino_siglip_fractal",
    "revla-d-gradual": "Sombit/openvla_flip_dino_gradual",
    "revla-ds-gradual": "INSAIT-Institute/ReVLA-Fractal",
}


def test_the_policy_folder_is_at_the_repo_root():
    assert policy_dir().name == "policies" and (policy_dir().parent / "ood_bench" / "policies").is_dir()


def test_every_named_policy_has_a_config():
    assert set(EXPECTED) <= set(list_policies())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_config_loads_with_paper_name_and_adapter(name):
    config = load_policy_config(name)
    display_name, adapter = EXPECTED[name]
    assert config["name"] == name and config["adapter"] == adapter
    if display_name:
        assert config["display_name"] == display_name
    assert config["checkpoint"] == CHECKPOINTS.get(name)


@pytest.mark.parametrize("name", sorted(set(EXPECTED) - {"scripted"}))
def test_learned_configs_validate_against_their_adapter(name):
    config = load_policy_config(name)
    settings = settings_from_config(adapter_class(config["adapter"]).settings_class, config)
    assert settings.checkpoint == config["checkpoint"]
    assert adapter_class(config["adapter"]).extra in ("openvla", "octo", "rt1")  # its framework's pip extra


def test_simpler_env_inference_facts_are_in_the_configs():
    openvla = load_policy_config("openvla")
    assert (openvla["unnorm_key"], openvla["prompt_format"], openvla["image_size"], openvla["resize"]) == (
        "fractal20220817_data", "raw", [224, 224], "area")
    assert (openvla["gripper"], openvla["sticky_repeat"]) == ("sticky_relative", 15)
    octo = load_policy_config("octo-base")
    assert (octo["unnorm_key"], octo["image_size"], octo["history"], octo["ensemble"], octo["sticky_repeat"]) == (
        "fractal20220817_data", [256, 256], 2, 4, 15)
    rt1 = load_policy_config("rt-1-x")
    assert (rt1["image_size"], rt1["gripper"], rt1["gripper_deadband"]) == ([320, 256], "raw", 0.01)


def test_openvla_family_differs_only_in_identity_and_checkpoint():
    identity = {"name", "display_name", "description", "checkpoint"}
    reference = {k: v for k, v in load_policy_config("openvla").items() if k not in identity}
    for name in ("openvla-fractal", "revla-d-flip", "revla-ds-flip", "revla-d-gradual", "revla-ds-gradual"):
        assert {k: v for k, v in load_policy_config(name).items() if k not in identity} == reference


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(UnknownPolicy) as info:
        make_policy("openvla-13b")
    message = str(info.value)
    assert "openvla-13b" in message and "revla-ds-gradual" in message and "\n" not in message
    with pytest.raises(KeyError):
        load_policy_config("../pyproject")


def _write_config(folder, name, adapter, **extra):
    lines = [f"name: {name}", f"display_name: {name}", f"adapter: {adapter}", "checkpoint: base-ckpt"]
    lines += [f"{k}: {v}" for k, v in extra.items()]
    (folder / f"{name}.yaml").write_text("\n".join(lines) + "\n")


def test_policy_dir_override_and_module_class_adapter(tmp_path, monkeypatch):
    monkeypatch.setenv(POLICY_DIR_ENV, str(tmp_path))
    _write_config(tmp_path, "counting", "policy_testkit:CountingPolicy", gripper=-1.0)
    assert list_policies() == ["counting"]
    policy = make_policy("counting")
    assert type(policy).__name__ == "CountingPolicy" and policy.config["gripper"] == -1.0
    assert policy.config["checkpoint"] == "base-ckpt"


def test_checkpoint_and_setting_overrides(tmp_path, monkeypatch):
    monkeypatch.setenv(POLICY_DIR_ENV, str(tmp_path))
    _write_config(tmp_path, "counting", "policy_testkit:CountingPolicy", gripper=-1.0)
    policy = make_policy("counting", checkpoint="/weights/elsewhere", gripper=1.0)
    assert policy.config["checkpoint"] == "/weights/elsewhere" and policy.config["gripper"] == 1.0
    assert load_policy_config("counting")["checkpoint"] == "base-ckpt"  # the file is untouched
    with pytest.raises(PolicyError, match="no setting"):
        make_policy("counting", griper=1.0)


def test_bad_configs_fail_loudly(tmp_path, monkeypatch):
    monkeypatch.setenv(POLICY_DIR_ENV, str(tmp_path))
    _write_config(tmp_path, "wrong-name", "scripted")
    (tmp_path / "wrong-name.yaml").write_text((tmp_path / "wrong-name.yaml").read_text().replace(
        "name: wrong-name", "name: other", 1))
    with pytest.raises(PolicyError, match="expected 'wrong-name'"):
        load_policy_config("wrong-name")
    (tmp_path / "partial.yaml").write_text("name: partial\nadapter: scripted\n")
    with pytest.raises(PolicyError, match="missing display_name, checkpoint$"):
        load_policy_config("partial")
    _write_config(tmp_path, "not-a-policy", "collections:OrderedDict")
    with pytest.raises(PolicyError, match="not a Policy subclass"):
        make_policy("not-a-policy")
    _write_config(tmp_path, "no-class", "nonsense")
    with pytest.raises(PolicyError, match="unknown adapter"):
        make_policy("no-class")


def test_adapter_settings_reject_typos_and_bad_values():
    config = load_policy_config("openvla")
    cls = adapter_class("openvla").settings_class
    with pytest.raises(PolicyError, match="unknown setting"):
        settings_from_config(cls, {**config, "unorm_key": "x"})
    with pytest.raises(PolicyError, match="prompt_format"):
        settings_from_config(cls, {**config, "prompt_format": "chat"})
    with pytest.raises(PolicyError, match="missing setting"):
        settings_from_config(cls, {k: v for k, v in config.items() if k != "unnorm_key"})
    octo = load_policy_config("octo-base")
    with pytest.raises(PolicyError, match="ensemble"):
        settings_from_config(adapter_class("octo").settings_class, {**octo, "ensemble": 3})


def test_remote_names_take_no_checkpoint():
    with pytest.raises(PolicyError, match="server"):
        make_policy("remote://127.0.0.1:1", checkpoint="x")
    with pytest.raises(PolicyError, match="server"):
        make_policy("remote://127.0.0.1:1", unnorm_key="x")


def test_builtin_adapters_point_at_policy_classes():
    for adapter in set(ADAPTERS) - {"scripted"}:  # scripted.py is not part of this package's tests
        assert adapter_class(adapter).__name__.endswith("Policy")


def test_scripted_config_builds_the_scripted_policy():
    policy = make_policy("scripted")
    assert type(policy).__name__ == "ScriptedPolicy" and policy.config["name"] == "scripted"
