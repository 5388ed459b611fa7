"""SimplerEnv's inference interface as an ood-bench ``Policy``: a user's class runs here as it runs in SimplerEnv.

SimplerEnv's inference classes (``simpler_env/policies/*``) are driven by its evaluator as

    model.reset(task_description)
    raw_action, action = model.step(image, task_description)      # once per control step
    env.step(np.concatenate([action["world_vector"], action["rot_axangle"], action["gripper"]]))
    # ... until action["terminate_episode"][0] > 0 (after that step) or the episode's horizon

and ``SimplerStylePolicy`` does exactly that inside ood-bench's runner: ``reset`` gets the episode's instruction,
``step`` the image SimplerEnv would give (uint8 (512, 640, 3) RGB of the overhead camera, green-screened), the
action dict becomes the env's 7-D action by that concatenation (``action_from_dict``) and ``terminate_episode``
ends the episode after its step (``should_terminate``).

A class that breaks the interface (``step`` not returning ``(raw_action, action)``, an action dict without one of
its four keys or with a part of the wrong size, an image of another shape than the class's ``image_shape``
attribute says it takes) raises ``PolicyContractError``: the run stops with one line. A model that raises or
returns NaN fails its episode, as any policy's.

The class is built with its constructor's keyword arguments from the policy's config (``--set KEY=VALUE``; a
``checkpoint`` argument gets ``--checkpoint``). Forks (one per connection of ``ood-bench serve``) take an instance
from a pool before building another, so one client at a time needs one loaded model.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import Any

import numpy as np

from .base import ACTION_SHAPE, Policy, PolicyContractError, PolicyError, observation_rgb
from .user_class import RESERVED, constructor_parameters, load_class

# SimplerEnv's action dict: the parts the evaluator concatenates into the env's action, and their sizes
ACTION_PARTS = (("world_vector", 3), ("rot_axangle", 3), ("gripper", 1))
TERMINATE = "terminate_episode"


def action_from_dict(action: Any, who: str = "step") -> np.ndarray:
    """The env's 7-D action from SimplerEnv's action dict, as its evaluator makes it:
    ``np.concatenate([world_vector, rot_axangle, gripper])``; ``PolicyContractError`` for a malformed dict."""
    if not isinstance(action, Mapping):
        raise PolicyContractError(f"{who} returned an action of type {type(action).__name__}, not SimplerEnv's "
                                  f"dict of world_vector (3), rot_axangle (3), gripper (1), terminate_episode (1)")
    parts = []
    for key, size in ACTION_PARTS:
        if key not in action:
            raise PolicyContractError(f"{who} returned an action dict without {key!r} (has: "
                                      f"{', '.join(map(str, action)) or 'nothing'}); SimplerEnv's has world_vector "
                                      f"(3), rot_axangle (3), gripper (1), terminate_episode (1)")
        part = _numeric(action[key], key, who)
        if part.size != size:
            raise PolicyContractError(f"{who} returned {key} of shape {part.shape}, expected ({size},)")
        parts.append(part)
    return np.concatenate(parts)


def terminate_requested(action: Mapping, who: str = "step") -> bool:
    """SimplerEnv's ``bool(action["terminate_episode"][0] > 0)``."""
    if TERMINATE not in action:
        raise PolicyContractError(f"{who} returned an action dict without {TERMINATE!r} (SimplerEnv's loop ends "
                                  f"the episode when its first value is > 0; return np.zeros(1) to go on)")
    flag = _numeric(action[TERMINATE], TERMINATE, who)
    if flag.size < 1:
        raise PolicyContractError(f"{who} returned an empty {TERMINATE}")
    return bool(flag[0] > 0)


def _numeric(value: Any, key: str, who: str) -> np.ndarray:
    try:
        return np.ravel(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError):
        raise PolicyContractError(f"{who} returned a non-numeric {key} ({type(value).__name__})") from None


def constructor_kwargs(cls: type, config: Mapping[str, Any]) -> dict[str, Any]:
    """The keyword arguments ``cls`` is built with: its constructor's parameters that ``config`` sets (all of its
    settings for a ``**kwargs`` constructor, ``checkpoint`` from ``--checkpoint``); a required one must be set."""
    parameters, takes_any = constructor_parameters(cls)
    kwargs = {k: config[k] for k in parameters if k in config and (k not in RESERVED or k == "checkpoint")}
    if takes_any:
        kwargs.update({k: v for k, v in config.items() if k not in RESERVED and k not in parameters})
    missing = [k for k, p in parameters.items() if p.default is p.empty and kwargs.get(k) is None]
    if missing:
        raise PolicyError(f"{cls.__name__}() needs {', '.join(missing)}: --set {missing[0]}=VALUE")
    if config.get("checkpoint") is not None and "checkpoint" not in parameters and not takes_any:
        raise PolicyError(f"{cls.__name__}() takes no checkpoint argument: give its own with --set KEY=VALUE")
    return kwargs


def build_instance(cls: type, config: Mapping[str, Any]):
    """``cls(**constructor_kwargs(cls, config))``; its constructor's failure as one line."""
    kwargs = constructor_kwargs(cls, config)
    try:
        return cls(**kwargs)
    except PolicyError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's constructor: one line, naming it
        raise PolicyError(f"{cls.__name__}(...) failed: {type(exc).__name__}: {' '.join(str(exc).split())}") from exc


class SimplerStylePolicy(Policy):
    """A SimplerEnv-style inference class (``config["adapter"]``: ``FILE.py:Class`` or ``module:Class``) as a
    ``Policy``."""

    needs_image = True

    def __init__(self, config: Mapping[str, Any] | None = None, _model: Any = None,
                 _pool: SimplerStylePolicy | None = None) -> None:
        super().__init__(config)
        self.model_class = load_class(self.config["adapter"])
        self.label = f"{self.model_class.__name__}.step"
        self.image_shape = getattr(self.model_class, "image_shape", None)
        self._owner = _pool  # the policy whose pool this fork's instance goes back to
        self._idle: list = []
        self._pool_lock = threading.Lock()
        self._model = _model if _model is not None else build_instance(self.model_class, self.config)
        self._terminate = False

    @property
    def model(self):
        """The user's instance (built again if this policy gave its own to a fork)."""
        if self._model is None:
            self._model = build_instance(self.model_class, self.config)
        return self._model

    def reset(self, instruction: str) -> None:
        self.model.reset(instruction)
        self._instruction = instruction
        self._terminate = False

    def act(self, observation: Mapping[str, Any]) -> np.ndarray:
        instruction = self._follow_instruction(observation)
        image = observation_rgb(observation)
        if self.image_shape is not None and tuple(image.shape) != tuple(self.image_shape):
            raise PolicyContractError(
                f"{self.model_class.__name__} takes images of shape {tuple(self.image_shape)} (its image_shape), this "
                f"benchmark gives SimplerEnv's {tuple(image.shape)}: resize inside step(), or drop image_shape")
        result = self.model.step(image, instruction)
        if not (isinstance(result, tuple) and len(result) == 2):
            raise PolicyContractError(f"{self.label} must return (raw_action, action), as SimplerEnv's inference "
                                      f"classes do; got {type(result).__name__}")
        action = result[1]
        vector = action_from_dict(action, self.label)
        self._terminate = terminate_requested(action, self.label)
        assert vector.shape == ACTION_SHAPE
        return vector

    def should_terminate(self) -> bool:
        return self._terminate

    def fork(self) -> SimplerStylePolicy:
        """A policy with an instance of its own: an idle one of this policy's pool, else this policy's own (the
        server's prototype never acts itself; if it does, it builds another), else a new one."""
        with self._pool_lock:
            model = self._idle.pop() if self._idle else None
            if model is None and self._model is not None:
                model, self._model = self._model, None
        return SimplerStylePolicy(self.config, _model=model, _pool=self)

    def close(self) -> None:
        """A fork gives its instance back to the pool; the policy that owns the pool closes every instance."""
        model, self._model = self._model, None
        if self._owner is not None:
            if model is not None:
                with self._owner._pool_lock:
                    self._owner._idle.append(model)
            return
        with self._pool_lock:
            models, self._idle = [model, *self._idle], []
        for instance in models:
            if instance is not None and callable(getattr(instance, "close", None)):
                instance.close()

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "interface": "simpler_env",
                "wraps": f"{self.model_class.__module__}:{self.model_class.__qualname__}"}
