"""Named policies: ``policies/<name>.yaml`` -> config dict -> adapter instance.

A config's ``adapter`` field names the class that runs it: one of ``ADAPTERS`` or a
``module:Class`` import string. The class is imported only when a policy is built, and built
as ``cls(config)``. The name ``remote://host:port`` gives a ``RemotePolicy`` client instead.

The config folder is the package's ``policies/`` data folder, or ``$OOD_BENCH_POLICY_DIR``. A loaded config's
``protocol`` is the whole protocol the policy runs under: the benchmark's (``scenes/suites.yaml``) with the
values its YAML states where its policy was published with another (Octo's 501 Hz physics).
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Any

import yaml

from .. import paths, protocol
from .base import Policy, PolicyError, UnknownPolicy

POLICY_DIR_ENV = "OOD_BENCH_POLICY_DIR"
REMOTE_PREFIX = "remote://"

ADAPTERS = {
    "scripted": "ood_bench.policies.scripted:ScriptedPolicy",
    "openvla": "ood_bench.policies.openvla:OpenVLAPolicy",
    "octo": "ood_bench.policies.octo:OctoPolicy",
    "rt1x": "ood_bench.policies.rt1x:RT1XPolicy",
}

REMOTE_OPTIONS = frozenset({"timeout_s", "connect_timeout_s", "token"})

REQUIRED_KEYS = ("name", "display_name", "adapter", "checkpoint", "extra")


def policy_dir() -> Path:
    """The folder of policy configs: ``$OOD_BENCH_POLICY_DIR`` or the package's ``policies/``."""
    override = os.environ.get(POLICY_DIR_ENV)
    if override:
        return Path(override).expanduser()
    return paths.data_file("policies")


def list_policies() -> list[str]:
    """Names of the configured policies, sorted."""
    folder = policy_dir()
    return sorted(path.stem for path in folder.glob("*.yaml")) if folder.is_dir() else []


def load_policy_config(name: str) -> dict[str, Any]:
    """The config of policy ``name``, checked for the keys every config has."""
    path = policy_dir() / f"{name}.yaml"
    if "/" in name or "\\" in name or not path.is_file():
        known = ", ".join(list_policies()) or "none"
        raise UnknownPolicy(f"unknown policy {name!r}; known: {known} (or remote://HOST:PORT)")
    try:
        config = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise PolicyError(f"{path}: not valid YAML ({exc})") from exc
    if not isinstance(config, dict):
        raise PolicyError(f"{path}: expected a mapping of settings")
    missing = [key for key in REQUIRED_KEYS if key not in config]
    if missing:
        raise PolicyError(f"{path}: missing {', '.join(missing)}")
    if config["name"] != name:
        raise PolicyError(f"{path}: name is {config['name']!r}, expected {name!r} (the file name)")
    config["protocol"] = _resolved_protocol(config.get("protocol"), source=f"{path} protocol")
    return config


def _resolved_protocol(stated: Any, changes: Any = None, *, source: str) -> dict[str, int]:
    """The whole protocol a policy runs under: the benchmark's (``scenes/suites.yaml``) with the values its
    config states (``stated``), then ``changes``; checked here, so that a bad value fails before any model loads."""
    try:
        return protocol.default().updated(stated, source).updated(changes, source).as_dict()
    except protocol.ProtocolError as exc:
        raise PolicyError(str(exc)) from None


def display_name(name: str, default: str | None = None) -> str:
    """The name tables show for policy ``name``: its config's ``display_name``, else ``default`` (the name its
    records carry), else the name itself."""
    try:
        return str(load_policy_config(name)["display_name"])
    except PolicyError:  # a policy without a config here (served from another checkout)
        return default or name


def adapter_class(adapter: str) -> type[Policy]:
    """Import the class an ``adapter`` field names."""
    target = ADAPTERS.get(adapter, adapter)
    module_name, _, class_name = target.partition(":")
    if not class_name:
        raise PolicyError(f"unknown adapter {adapter!r}; known: {', '.join(ADAPTERS)} or 'module:Class'")
    module = importlib.import_module(module_name)
    try:
        cls = getattr(module, class_name)
    except AttributeError:
        raise PolicyError(f"adapter {adapter!r}: {module_name} has no {class_name}") from None
    if not (isinstance(cls, type) and issubclass(cls, Policy)):
        raise PolicyError(f"adapter {adapter!r}: {target} is not a Policy subclass")
    return cls


def apply_overrides(config: dict[str, Any], checkpoint: str | None = None, **overrides: Any) -> dict[str, Any]:
    """A copy of ``config`` with ``checkpoint`` and ``overrides`` applied.

    Only settings the config already has can be overridden, so that a typo fails loudly.
    """
    unknown = sorted(set(overrides) - set(config))
    if unknown:
        raise PolicyError(
            f"policy {config.get('name')!r} has no setting(s) {', '.join(unknown)}; "
            f"known: {', '.join(sorted(config))}"
        )
    merged = {**config, **overrides}
    if "protocol" in overrides:  # a partial protocol replaces only the values it states
        merged["protocol"] = _resolved_protocol(config["protocol"], overrides["protocol"],
                                                source=f"policy {config.get('name')!r} protocol override")
    if checkpoint is not None:
        merged["checkpoint"] = checkpoint
    return merged


def make_policy(name: str, checkpoint: str | None = None, **overrides: Any) -> Policy:
    """Build the policy ``name`` (a config name or ``remote://host:port``).

    ``checkpoint`` replaces the config's checkpoint (a local path or a hub id); ``overrides``
    replace other settings. For a remote policy, ``timeout_s``, ``connect_timeout_s`` and ``token`` may be
    given; its checkpoint and settings belong to the server.
    """
    if name.startswith(REMOTE_PREFIX):
        from .client import RemotePolicy

        if checkpoint is not None:
            raise PolicyError(
                "a remote policy's checkpoint is chosen on the server: ood-bench serve --policy NAME --checkpoint PATH"
            )
        unknown = sorted(set(overrides) - REMOTE_OPTIONS)
        if unknown:
            raise PolicyError(
                f"a remote policy takes only {', '.join(sorted(REMOTE_OPTIONS))}; its other settings "
                f"belong to the server (got {', '.join(unknown)})"
            )
        return RemotePolicy(name, **overrides)
    return build_policy(apply_overrides(load_policy_config(name), checkpoint, **overrides))


def build_policy(config: dict[str, Any]) -> Policy:
    """The policy a loaded config (overrides applied) describes, built by its adapter."""
    return adapter_class(config["adapter"])(config)
