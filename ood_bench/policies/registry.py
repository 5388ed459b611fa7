"""Named policies: ``policies/<name>.yaml`` -> config dict -> adapter instance.

A config's ``adapter`` field names the class that runs it: one of ``ADAPTERS``, or a class of the user's,
``module:Class`` or ``path/to/file.py:Class`` (relative to the YAML's folder; ``user_class.py``): a ``Policy``
subclass or a SimplerEnv-style inference class (``simpler_style.py``). The class is imported only when a policy is
built, and built as ``cls(config)``. The name ``remote://host:port`` gives a ``RemotePolicy`` client instead, and
a class spec given as the policy itself (``make_policy("my_policy.py:MyPolicy")``) a config made from the class
(``class_config``: its name, display name, protocol and settings).

The config folder is the package's ``policies/`` data folder, or ``$OOD_BENCH_POLICY_DIR``. A loaded config's
``protocol`` is the whole protocol the policy runs under: the benchmark's (``scenes/suites.yaml``) with the
values its YAML states where its policy was published with another (Octo's 501 Hz physics).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from ..benchmark import paths, protocol
from . import user_class
from .base import Policy, PolicyError, UnknownPolicy, one_line

POLICY_DIR_ENV = "OOD_BENCH_POLICY_DIR"
REMOTE_PREFIX = "remote://"

ADAPTERS = {
    "scripted": "ood_bench.policies.oracle.scripted:ScriptedPolicy",
    "openvla": "ood_bench.policies.adapters.openvla:OpenVLAPolicy",
    "octo": "ood_bench.policies.adapters.octo:OctoPolicy",
    "rt1x": "ood_bench.policies.adapters.rt1x:RT1XPolicy",
}

REMOTE_OPTIONS = frozenset({"timeout_s", "connect_timeout_s", "token"})

REQUIRED_KEYS = ("name", "display_name", "adapter", "checkpoint")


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
    adapter = str(config["adapter"])
    if adapter not in ADAPTERS and user_class.is_class_spec(adapter):  # a user's class: its file and sha256
        config["adapter"] = user_class.absolute_spec(adapter, path.parent)
        config["source"] = user_class.source_of(config["adapter"])
    # the whole protocol, checked here so that a bad value fails before any model loads
    config["protocol"] = _protocol(config.get("protocol"), source=f"{path} protocol")
    return config


def _protocol(*stated: Any, source: str) -> dict[str, int]:
    try:
        return protocol.resolve(*stated, source=source).as_dict()
    except protocol.ProtocolError as exc:  # a policy's config is at fault: a PolicyError, as any other setting
        raise PolicyError(str(exc)) from None


def display_name(name: str, default: str | None = None) -> str:
    """The name tables show for policy ``name``: its config's ``display_name``, else ``default`` (the name its
    records carry), else the name itself."""
    try:
        return str(load_policy_config(name)["display_name"])
    except PolicyError:  # a policy without a config here (served from another checkout)
        return default or name


def adapter_class(adapter: str) -> type[Policy]:
    """Import the class an ``adapter`` field names; a SimplerEnv-style class is run by ``SimplerStylePolicy``."""
    target = ADAPTERS.get(adapter, adapter)
    if not user_class.is_class_spec(target):
        raise PolicyError(f"unknown adapter {adapter!r}; known: {', '.join(ADAPTERS)}, 'module:Class' or "
                          f"'path/to/file.py:Class'")
    cls = user_class.load_class(target)
    if user_class.interface_of(cls, target) == "simpler_env":
        from .simpler_style import SimplerStylePolicy

        return SimplerStylePolicy
    return cls


def class_config(spec: str, name: str | None = None) -> dict[str, Any]:
    """The config of a user's class given as the policy (``FILE.py:Class``, ``module:Class``): its name (``name``,
    else the class's ``name``, else its class name) and display name, its protocol (the benchmark's with the
    class's ``protocol`` deviations), its settings and its ``source`` (file and sha256)."""
    spec = user_class.absolute_spec(spec)
    cls = user_class.load_class(spec)
    interface = user_class.interface_of(cls, spec)
    policy_name, display = user_class.class_names(cls, name)
    if policy_name in list_policies():
        raise PolicyError(f"policy name {policy_name!r} is taken by {policy_dir() / policy_name}.yaml; "
                          f"give this class another with --name NAME")
    doc = (cls.__doc__ or "").strip().splitlines()
    config = {"name": policy_name, "display_name": display, "description": doc[0] if doc else "",
              "adapter": spec, "checkpoint": None, **user_class.class_settings(cls, interface)}
    config["protocol"] = _protocol(getattr(cls, "protocol", None), source=f"{spec} protocol")
    config["source"] = user_class.source_of(spec)
    return config


def resolve_config(policy: str, checkpoint: str | None = None, overrides: dict | None = None,
                   name: str | None = None) -> dict[str, Any]:
    """The config of a policy built here, ``overrides`` and ``checkpoint`` applied: a YAML's
    (``policies/<name>.yaml``) or a class's (``FILE.py:Class``, ``module:Class``; ``name`` renames it)."""
    overrides = dict(overrides or {})
    fixed = sorted(set(overrides) & {"name", "adapter", "source"})
    if fixed:  # what names the policy and its code: its records and resumed runs are keyed by them
        raise PolicyError(f"--set {', '.join(fixed)}: not a setting (a class's name is --name NAME, a YAML's its "
                          f"file name)")
    if not user_class.is_class_spec(policy):
        if name is not None:
            raise PolicyError(f"--name names a policy class (FILE.py:Class or module:Class); {policy!r} is named "
                              f"by its YAML")
        return apply_overrides(load_policy_config(policy), checkpoint, **overrides)
    config = class_config(policy, name)
    cls = user_class.load_class(config["adapter"])
    if user_class.interface_of(cls, config["adapter"]) == "simpler_env":
        from .simpler_style import constructor_kwargs

        if user_class.constructor_parameters(cls)[1]:  # a **kwargs constructor takes any setting
            config.update({k: None for k in overrides if k not in config})
        config = apply_overrides(config, checkpoint, **overrides)
        constructor_kwargs(cls, config)  # a required argument left unset fails here, before any worker starts
        return config
    return apply_overrides(config, checkpoint, **overrides)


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
        merged["protocol"] = _protocol(config["protocol"], overrides["protocol"],
                                       source=f"policy {config.get('name')!r} protocol override")
    if checkpoint is not None:
        merged["checkpoint"] = checkpoint
    return merged


def make_policy(name: str, checkpoint: str | None = None, policy_name: str | None = None, **overrides: Any) -> Policy:
    """Build the policy ``name`` (a config name, a class spec ``FILE.py:Class`` / ``module:Class``, or
    ``remote://host:port``).

    ``checkpoint`` replaces the config's checkpoint (a local path or a hub id); ``overrides``
    replace other settings; ``policy_name`` names a class's policy (``--name``). For a remote policy, ``timeout_s``,
    ``connect_timeout_s`` and ``token`` may be given; its checkpoint and settings belong to the server.
    """
    if name.startswith(REMOTE_PREFIX):
        from .serving.client import RemotePolicy

        if checkpoint is not None or policy_name is not None:
            raise PolicyError(
                "a remote policy's checkpoint and name are chosen on the server: ood-bench serve --policy NAME "
                "--checkpoint PATH [--name NAME]"
            )
        unknown = sorted(set(overrides) - REMOTE_OPTIONS)
        if unknown:
            raise PolicyError(
                f"a remote policy takes only {', '.join(sorted(REMOTE_OPTIONS))}; its other settings "
                f"belong to the server (got {', '.join(unknown)})"
            )
        return RemotePolicy(name, **overrides)
    return build_policy(resolve_config(name, checkpoint, overrides, policy_name))


def build_policy(config: dict[str, Any]) -> Policy:
    """The policy a loaded config (overrides applied) describes, built by its adapter; a user's class only if its
    file is still the one the config recorded."""
    cls = adapter_class(config["adapter"])
    if not config.get("source"):
        return cls(config)
    user_class.verify_source(config["source"])
    try:
        return cls(config)
    except PolicyError:
        raise
    except Exception as exc:  # a user's class that fails to build: one line naming it, as any bad input
        raise PolicyError(f"{config['adapter']}: building it failed: {type(exc).__name__}: {one_line(exc)}") from exc
