"""The base of the adapters that load a model (RT-1-X, Octo, OpenVLA): settings, checkpoint, forks.

``LearnedPolicy`` reads the adapter's settings dataclass from the config, resolves the checkpoint setting to
a local directory or a model-hub id (with a one-line ``PolicyUnavailable`` naming the fix when it can be
neither, within seconds when a hub id is neither cached nor reachable), and forks: a fork shares every
loaded attribute (model, processor, statistics) and gets fresh per-episode state from
``_new_episode_state``, which is all a subclass defines for it. The remote server gives each connection a
fork, so one model serves them all.

``act`` is three phases (``batching.py``): ``prepare`` (per-episode work before the model, on this fork),
``infer`` (the framework's one-sample call) and ``finish`` (per-episode work after it). A subclass defines
them, and ``infer_batch``: one forward pass for the prepared requests of any forks of one model, which the
server uses to batch its connections' requests; its results equal ``infer``'s within float tolerance.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from .. import conversions
from ..base import Policy, PolicyUnavailable
from ..checkpoints import CHECKPOINT_DIR_ENV, hub_snapshot, local_checkpoint, looks_like_path
from ..settings import settings_from_config


class LearnedPolicy(Policy):
    """A policy whose model is loaded from ``settings.checkpoint``.

    Subclasses set ``settings_class`` (a frozen dataclass with a ``checkpoint`` field), ``label`` (the
    model's name in messages) and ``extra`` (the pip extra that installs its framework), call
    ``super().__init__(config)`` before loading, and put every per-episode attribute in
    ``_new_episode_state``. ``hub_prefix`` is prepended to hub ids (``None``: the checkpoint must be a local
    directory, and ``checkpoint_hint`` says where to get one).
    """

    settings_class: ClassVar[type]
    label: ClassVar[str]
    extra: ClassVar[str]
    hub_prefix: ClassVar[str | None] = ""
    checkpoint_hint: ClassVar[str] = "pass --checkpoint PATH_OR_HUB_ID"

    def __init__(self, config: Mapping[str, Any]) -> None:
        super().__init__(config)
        self.settings = settings_from_config(self.settings_class, self.config)

    def checkpoint_source(self) -> str:
        """The local directory ``settings.checkpoint`` names, else the hub id's cached snapshot folder (loaded
        from disk, no network call), else the hub id (with ``hub_prefix``) for the framework to download; an id
        neither cached nor reachable fails in seconds with one line (``checkpoints.hub_snapshot``)."""
        checkpoint = self.settings.checkpoint
        path = local_checkpoint(checkpoint)
        if path is not None:
            return str(path)
        if self.hub_prefix is None:
            raise PolicyUnavailable(f"{self.label} checkpoint directory {checkpoint!r} not found: "
                                    f"{self.checkpoint_hint}, and pass --checkpoint PATH or set {CHECKPOINT_DIR_ENV}")
        repo_id = checkpoint.removeprefix(self.hub_prefix)
        if looks_like_path(repo_id):
            raise PolicyUnavailable(f"{self.label} checkpoint directory {checkpoint!r} does not exist: {self.checkpoint_hint}")
        snapshot = hub_snapshot(repo_id, label=self.label)
        return snapshot if snapshot is not None else self.hub_prefix + repo_id

    def scaled_action(self, world_vector, rotation, gripper: float) -> np.ndarray:
        """The env's 7-D action: translation and axis-angle rotation times ``settings.action_scale``."""
        scale = self.settings.action_scale
        return conversions.assemble_action(world_vector * scale, rotation * scale, gripper)

    def _new_episode_state(self) -> None:
        """Create every per-episode attribute (gripper, history, PRNG, ...); ``__init__`` and ``fork`` call it."""

    # act = finish(infer(prepare(observation))) ---------------------------------------------------

    def act(self, observation: Mapping[str, Any]) -> np.ndarray:
        return self.finish(self.infer(self.prepare(observation)))

    @property
    def can_batch(self) -> bool:
        return True

    def prepare(self, observation: Mapping[str, Any]) -> Any:
        """The model's input for this observation, updating this fork's pre-model state."""
        raise NotImplementedError

    def infer(self, request: Any) -> Any:
        """The model's output for one prepared request, by the framework's one-sample call."""
        raise NotImplementedError

    def infer_batch(self, requests: Sequence[Any]) -> list[Any]:
        """The model's outputs for requests prepared by any forks of this model: one forward pass where the
        adapter can batch (subclasses override this), else one ``infer`` per request."""
        return [self.infer(request) for request in requests]

    def finish(self, output: Any) -> np.ndarray:
        """The env's action from the model's output, updating this fork's post-model state."""
        raise NotImplementedError

    def fork(self) -> LearnedPolicy:
        """A policy sharing this one's loaded model, with its own episode state."""
        twin = object.__new__(type(self))
        twin.__dict__.update(self.__dict__)
        twin._instruction = None
        twin._new_episode_state()
        return twin
