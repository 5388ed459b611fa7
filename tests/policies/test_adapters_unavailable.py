"""A missing framework makes a learned policy unavailable with a one-line fix; bad settings fail first."""

import sys

import pytest

from ood_bench.policies import PolicyError, PolicyUnavailable, make_policy

CASES = [
    ("openvla", "transformers", "OpenVLA needs its framework, in its own environment: bash scripts/setup_policy_env.sh openvla"),
    ("revla-ds-flip", "torch", "OpenVLA needs its framework, in its own environment: bash scripts/setup_policy_env.sh openvla"),
    ("octo-base", "jax", "Octo needs its framework, in its own environment: bash scripts/setup_policy_env.sh octo"),
    ("octo-small", "octo", "Octo needs its framework, in its own environment: bash scripts/setup_policy_env.sh octo"),
    ("rt-1-x", "tensorflow", "RT-1-X needs its framework, in its own environment: bash scripts/setup_policy_env.sh rt1"),
]


@pytest.mark.parametrize("name, module, message", CASES)
def test_missing_framework_names_the_extra(monkeypatch, name, module, message):
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` fail, installed or not
    with pytest.raises(PolicyUnavailable) as info:
        make_policy(name)
    text = str(info.value)
    assert text.startswith(message) and module in text and "\n" not in text


@pytest.mark.parametrize("name, setting", [("openvla", {"dtype": "float8"}), ("octo-base", {"ensemble": 3}),
                                           ("rt-1-x", {"gripper": "sticky_relative"})])
def test_settings_are_checked_before_any_framework_is_needed(monkeypatch, name, setting):
    for module in ("torch", "transformers", "jax", "octo", "tensorflow"):
        monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(PolicyError, match=next(iter(setting))) as info:
        make_policy(name, **setting)
    assert not isinstance(info.value, PolicyUnavailable)
