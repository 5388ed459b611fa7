"""A user's policy class, named by its file or its module: ``path/to/my_policy.py:MyPolicy``, ``my_pkg.policy:MyPolicy``.

A policy need not live in this repository. ``ood-bench run --policy FILE.py:Class`` (or ``module:Class``, or a
``policies/<name>.yaml`` whose ``adapter`` names one) loads the class and runs it as any named policy. Two
interfaces are accepted (``interface_of``):

- ``"policy"``: a subclass of ``ood_bench.policies.Policy`` (``reset(instruction)``, ``act(observation)``), built
  as ``cls(config)``;
- ``"simpler_env"``: SimplerEnv's inference interface, a class with ``reset(task_description)`` and
  ``step(image, task_description) -> (raw_action, action)``, wrapped by ``simpler_style.SimplerStylePolicy``.

A file is imported under a module name of its own (its folder put first on ``sys.path``, as ``python FILE`` would,
so that its sibling modules import), once per process. What a run records of the class is its ``source``: the
spec as given, the file that defines it and that file's sha256. A worker that builds the policy checks the
file is still the one the run recorded (``verify_source``), so a run's records all come from one version of it.

The class may state, as class attributes: ``name`` and ``display_name`` (else its class name),
``protocol`` (where its published protocol differs from the benchmark's, e.g. ``{"sim_freq": 501}``) and, for a
``Policy`` subclass, ``default_config`` (its settings, which ``--set KEY=VALUE`` overrides). A SimplerEnv-style
class's settings are its constructor's keyword arguments.

Nothing here imports a framework: importing the user's file does, in the environment that builds the policy.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import json
import re
import sys
from pathlib import Path
from typing import Any

from .base import Policy, PolicyError, one_line

REMOTE_PREFIX = "remote://"
_MODULE = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")  # a policy name: a run folder and a table row are named after it
# keys of a policy config that are ood-bench's, never a constructor argument of a SimplerEnv-style class
RESERVED = ("name", "display_name", "description", "adapter", "checkpoint", "protocol", "source")


def is_class_spec(text: str) -> bool:
    """Whether ``text`` names a class: ``FILE.py:Class`` or ``dotted.module:Class`` (not a name, not remote://)."""
    where, sep, class_name = str(text).rpartition(":")
    if not sep or text.startswith(REMOTE_PREFIX) or not class_name.isidentifier():
        return False
    return where.endswith(".py") or bool(_MODULE.match(where))


def _split(spec: str) -> tuple[str, str]:
    if not is_class_spec(spec):
        raise PolicyError(f"expected FILE.py:Class or module:Class, got {spec!r}")
    where, _, class_name = spec.rpartition(":")
    return where, class_name


def is_file_spec(spec: str) -> bool:
    return _split(spec)[0].endswith(".py")


def absolute_spec(spec: str, base: Path | None = None) -> str:
    """``spec`` with its file as an absolute path (relative to ``base``, default the working directory); a
    module spec as it is. Workers and resumed runs then find the same file wherever they start."""
    where, class_name = _split(spec)
    if not where.endswith(".py"):
        return spec
    path = Path(where).expanduser()
    if not path.is_absolute():
        path = (base or Path.cwd()) / path
    return f"{path.resolve()}:{class_name}"


def _file_of(spec: str) -> Path:
    """The file that defines the spec's class (found without importing a module spec's module)."""
    where, _ = _split(spec)
    if where.endswith(".py"):
        path = Path(where)
        if not path.is_file():
            raise PolicyError(f"no policy file {where} (FILE.py:Class names a Python file)")
        return path
    try:
        found = importlib.util.find_spec(where)
    except (ImportError, ValueError) as exc:
        raise PolicyError(f"cannot find module {where} ({one_line(exc)})") from None
    if found is None or not found.origin or not Path(found.origin).is_file():
        raise PolicyError(f"no module named {where!r} here (a file needs its path: path/to/{where}.py:Class)")
    return Path(found.origin)


def sha256_of(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def source_of(spec: str) -> dict[str, str]:
    """What a run records of the class ``spec`` (absolute) names: the spec, its file and the file's sha256."""
    path = _file_of(spec)
    return {"spec": spec, "file": str(path.resolve()), "sha256": sha256_of(path), "class": _split(spec)[1]}


def source_label(source: dict | None) -> str | None:
    """One line that identifies a class's code: a resumed run must have the same (``RunStore``'s identity)."""
    return None if not source else f"{source['spec']} (sha256 {source['sha256']})"


def verify_source(source: dict) -> None:
    """Refuse to build a class whose file is no longer the one its config recorded."""
    path = Path(source["file"])
    if not path.is_file():
        raise PolicyError(f"the policy file {path} is gone")
    now = sha256_of(path)
    if now != source["sha256"]:
        raise PolicyError(f"{path} changed since this policy's config was made (sha256 {source['sha256'][:12]} "
                          f"-> {now[:12]}); start the run again to record the new version")


def _import_file(path: Path):
    path = path.resolve()
    name = f"ood_bench_user_{hashlib.sha1(str(path).encode()).hexdigest()[:10]}_{re.sub(r'[^0-9A-Za-z_]', '_', path.stem)}"
    if name in sys.modules:
        return sys.modules[name]
    if str(path.parent) not in sys.path:
        sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:
        del sys.modules[name]
        raise _import_failure(str(path), exc) from exc
    return module


def _import_failure(where: str, exc: BaseException) -> PolicyError:
    hint = ""
    if isinstance(exc, ImportError):
        hint = (" (import it where its framework is installed: `ood-bench serve --policy FILE:Class` in the "
                "model's environment, `ood-bench run --policy remote://HOST:PORT` beside the simulator)")
    return PolicyError(f"cannot import {where}: {type(exc).__name__}: {one_line(exc)}{hint}")


def load_class(spec: str) -> type:
    """The class ``spec`` names, imported; one-line ``PolicyError`` for a missing file, module or class."""
    where, class_name = _split(spec)
    if where.endswith(".py"):
        module = _import_file(_file_of(spec))
    else:
        _file_of(spec)  # a module that is not installed here: say so rather than import it
        try:
            module = importlib.import_module(where)
        except (Exception, SystemExit) as exc:
            raise _import_failure(where, exc) from exc
    cls = getattr(module, class_name, None)
    if cls is None:
        classes = sorted(n for n, v in vars(module).items() if isinstance(v, type) and v.__module__ == module.__name__)
        raise PolicyError(f"{where} defines no {class_name!r} (its classes: {', '.join(classes) or 'none'})")
    if not isinstance(cls, type):
        raise PolicyError(f"{spec}: {class_name} is a {type(cls).__name__}, not a class")
    return cls


def interface_of(cls: type, spec: str) -> str:
    """``"policy"`` (an ood-bench ``Policy``) or ``"simpler_env"`` (SimplerEnv's ``reset`` / ``step``)."""
    if issubclass(cls, Policy):
        if inspect.isabstract(cls):
            raise PolicyError(f"{spec}: {cls.__name__} does not define {', '.join(sorted(cls.__abstractmethods__))}")
        return "policy"
    has = {m: callable(getattr(cls, m, None)) for m in ("reset", "step", "act")}
    if has["step"] and has["reset"]:
        return "simpler_env"
    if has["act"]:
        raise PolicyError(f"{spec}: {cls.__name__} has act() but is not a Policy subclass: derive it from "
                          f"ood_bench.policies.Policy, or give it SimplerEnv's reset(task_description) and step(image, "
                          f"task_description)")
    missing = "reset(task_description)" if has["step"] else "step(image, task_description)"
    raise PolicyError(f"{spec}: {cls.__name__} is not a Policy subclass and has no {missing}: a policy class is an "
                      f"ood_bench.policies.Policy or has SimplerEnv's reset(task_description) and "
                      f"step(image, task_description) -> (raw_action, action)")


def constructor_parameters(cls: type) -> tuple[dict[str, inspect.Parameter], bool]:
    """A SimplerEnv-style class's keyword-capable constructor parameters, and whether it takes ``**kwargs``."""
    try:
        parameters = inspect.signature(cls).parameters
    except (TypeError, ValueError):
        return {}, True
    named = {k: p for k, p in parameters.items()
             if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    return named, any(p.kind is p.VAR_KEYWORD for p in parameters.values())


def _recordable(value: Any) -> bool:
    try:
        json.dumps(value)
    except (TypeError, ValueError):
        return False
    return True


def class_settings(cls: type, interface: str) -> dict[str, Any]:
    """The settings a class states, for its config (``--set`` overrides them): a ``Policy``'s ``default_config``,
    a SimplerEnv-style class's constructor arguments with their defaults (None for a required one)."""
    if interface == "policy":
        defaults = getattr(cls, "default_config", None) or {}
        if not isinstance(defaults, dict):
            raise PolicyError(f"{cls.__name__}.default_config must be a dict of settings")
        reserved = sorted(k for k in defaults if k in RESERVED and k != "checkpoint")
        if reserved:
            raise PolicyError(f"{cls.__name__}.default_config: {', '.join(reserved)} are not settings (use the class's "
                              f"name / display_name / protocol attributes)")
        return dict(defaults)
    parameters, _ = constructor_parameters(cls)
    out = {}
    for key, parameter in parameters.items():
        default = None if parameter.default is parameter.empty else parameter.default
        if (key not in RESERVED or key == "checkpoint") and _recordable(default):
            out[key] = default
    return out


def class_names(cls: type, name: str | None) -> tuple[str, str]:
    """(name, display name): ``name`` (``--name``) for both, else the class's ``name`` / ``display_name``
    attributes, else its class name."""
    if name is None:
        stated = getattr(cls, "name", None)
        name = stated if isinstance(stated, str) and stated else cls.__name__
        display = getattr(cls, "display_name", None)
        display = display if isinstance(display, str) and display else name
    else:
        display = name
    if not NAME.match(name):
        raise PolicyError(f"policy name {name!r}: use letters, digits, '.', '_' and '-' (it names the run folder); "
                          f"--name NAME gives another")
    return name, display
