"""Octo adapter (octo-base, octo-small), as SimplerEnv's ``OctoInference`` for the Google robot.

Written against octo 1.0 (octo-models/octo at 653c54a, the commit SimplerEnv evaluates), whose
``OctoModel.sample_actions(observations, tasks, pad_mask=None, ..., rng=...)`` reads the history's pad mask
from ``observations["pad_mask"]``. Octo 1.5 renamed it ``timestep_pad_mask`` (and changed the checkpoints'
example batch): the adapter refuses a 1.5 model at load time with a one-line error instead of failing at
the first step.

Per step: resize to 256x256 with TF's lanczos3 (antialias), as SimplerEnv does, where TensorFlow is
importable (it is in octo's environment), else with Pillow's LANCZOS (up to a few grey levels apart; the
record says which ran); push into a 2-frame history with its pad mask, sample a chunk of 4 normalised
actions with the next PRNG key, ensemble the chunks of the last 4 steps (uniform average), unnormalise
with the mean/std of ``dataset_statistics[unnorm_key]`` on all 7 dims, turn the Euler rotation into a
rotation vector and the gripper into SimplerEnv's relative sticky gripper command.

Batched (``infer_batch``, a server gathering its connections' requests): ``sample_actions`` vmapped over the
requests (each its own history, task and PRNG key), so every episode samples the noise its own key gives, as
when called alone; the ensembler and the gripper stay with each episode's fork.

PRNG (``rng:``): SimplerEnv builds ``PRNGKey(seed)``, splits it 5 times (to match Octo's server), then once
per step, and never resets it: one process runs the 25 (coke can) or 9 (OOD) positions of one robot
texture and setting in turn, x outer and y inner, so the key an episode starts from depends on its place
in that loop. ``simpler_process`` (the default) reproduces that key exactly: an episode at place k starts
from the key advanced k * max_episode_steps splits (SimplerEnv calls the model once per step, 80 steps an
episode); the runner passes the place as ``observation["episode_index"]``, so this holds whatever order,
worker or resume ran the episode. Without it (a caller driving episodes itself) the key simply carries on
from the previous episode, as in SimplerEnv. ``per_episode`` rebuilds the key at every reset: every
episode starts from the same key, as SimplerEnv's first episode of each process does.

jax and octo are imported in the constructor, not at module import.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...benchmark import protocol
from ...benchmark.rotations import euler_xyz_to_axis_angle
from .. import conversions
from ..base import PolicyError, PolicyUnavailable, observation_rgb, one_line
from ..extras import require
from ..settings import LearnedSettings, check_choice, check_learned, check_number, check_positive_int, check_text
from .learned import LearnedPolicy

RNG_PRESPLITS = 5  # SimplerEnv splits the initial key 5 times "to match octo server's inference seeds"
RNG_MODES = ("simpler_process", "per_episode")
OCTO_SOURCE = "octo 1.0 (octo-models/octo@653c54a)"


@dataclass(frozen=True)
class OctoSettings(LearnedSettings):
    unnorm_key: str
    sticky_repeat: int = 15
    ensemble_temperature: float = 0.0
    action_horizon: int = 4
    seed: int = 0
    rng: str = "simpler_process"

    def __post_init__(self) -> None:
        check_learned(self, resize=conversions.LANCZOS_BACKENDS, gripper=("sticky_relative",))
        check_text("unnorm_key", self.unnorm_key)
        check_positive_int("sticky_repeat", self.sticky_repeat)
        check_positive_int("history", self.history)
        check_positive_int("action_horizon", self.action_horizon)
        # ensemble 1 executes the first action of each chunk; otherwise it must span the chunk
        check_choice("ensemble", self.ensemble, (1, self.action_horizon))
        check_number("ensemble_temperature", self.ensemble_temperature)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        check_choice("rng", self.rng, RNG_MODES)


class OctoPolicy(LearnedPolicy):
    """An Octo checkpoint (``OctoModel.load_pretrained``) driven like SimplerEnv drives it."""

    settings_class = OctoSettings
    label = "Octo"
    extra = "octo"
    hub_prefix = "hf://"

    def __init__(self, config: Mapping[str, Any]) -> None:
        super().__init__(config)
        self.steps_per_episode = protocol.resolve(self.config.get("protocol")).max_episode_steps
        self._jax = require("jax", policy=self.label, extra=self.extra)
        octo_model = require("octo.model.octo_model", policy=self.label, extra=self.extra)
        check_octo_1_0_api(octo_model.OctoModel)
        try:
            self.resize_backend = conversions.lanczos_backend(self.settings.resize)
        except ImportError as exc:
            raise PolicyUnavailable(f"resize: lanczos_tf needs TensorFlow ({one_line(exc)}); use resize: lanczos") from exc
        self.source = self.checkpoint_source()  # a local directory, a cached hub snapshot, or hf://<id> to download
        try:
            self.model = octo_model.OctoModel.load_pretrained(self.source)
        except Exception as exc:  # hub errors (OSError), tf.io NotFoundError (an OpError), orbax errors
            raise PolicyUnavailable(
                f"cannot load Octo checkpoint {self.settings.checkpoint!r} ({type(exc).__name__}: "
                f"{one_line(exc)[:300]}): download it with `huggingface-cli download "
                f"{self.settings.checkpoint}` or pass --checkpoint PATH"
            ) from exc
        check_octo_1_0_checkpoint(self.model, self.settings.checkpoint)
        self.action_mean, self.action_std = self._action_statistics()
        self._sample_batch = None  # sample_actions vmapped over requests, compiled at the first batch
        self._new_episode_state()

    def _action_statistics(self) -> tuple[np.ndarray, np.ndarray]:
        statistics = self.model.dataset_statistics
        if self.settings.unnorm_key not in statistics:
            raise PolicyError(
                f"unnorm_key {self.settings.unnorm_key!r} is not in the checkpoint's dataset_statistics "
                f"(available: {', '.join(sorted(statistics))})"
            )
        action = statistics[self.settings.unnorm_key]["action"]
        return np.asarray(action["mean"], dtype=np.float64), np.asarray(action["std"], dtype=np.float64)

    def _initial_rng(self) -> Any:
        rng = self._jax.random.PRNGKey(self.settings.seed)
        for _ in range(RNG_PRESPLITS):
            rng, _ = self._jax.random.split(rng)
        return rng

    def _new_episode_state(self) -> None:
        s = self.settings
        self._history = conversions.FrameHistory(s.history)
        self._ensembler = conversions.ActionEnsembler(s.action_horizon, s.ensemble_temperature)
        self._gripper = conversions.StickyGripper(s.sticky_repeat)
        self._rng = self._initial_rng()
        self._episode_keys: dict[int, Any] = {}  # SimplerEnv's process key at each episode start (simpler_process)
        self._episode_started = False
        self._task = None

    def episode_key(self, index: int) -> Any:
        """The key SimplerEnv's process holds when its episode number ``index`` (0-based) starts.

        SimplerEnv splits once per model call, ``max_episode_steps`` calls an episode; keys at episode
        starts are cached, so a worker pays for each split of its process at most once.
        """
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0:
            raise PolicyError(f"episode_index must be a non-negative integer, got {index!r}")
        index = int(index)
        if index not in self._episode_keys:
            done = max((k for k in self._episode_keys if k < index), default=None)
            key = self._initial_rng() if done is None else self._episode_keys[done]
            splits = (index - (0 if done is None else done)) * self.steps_per_episode
            self._episode_keys[index] = _advance_key(self._jax, key, splits)
        return self._episode_keys[index]

    # Protocol --------------------------------------------------------------------------------

    def reset(self, instruction: str) -> None:
        self._instruction = instruction
        self._task = self.model.create_tasks(texts=[instruction])
        self._history.reset()
        self._ensembler.reset()
        self._gripper.reset()
        self._episode_started = False
        if self.settings.rng == "per_episode":
            self._rng = self._initial_rng()

    def prepare(self, observation: Mapping[str, Any]) -> tuple[dict, Any, Any]:
        """The model's inputs for this step: the frame history with its pad mask, the task, the next PRNG key."""
        self._follow_instruction(observation)
        if not self._episode_started:
            self._episode_started = True
            index = observation.get("episode_index")
            if self.settings.rng == "simpler_process" and index is not None:
                self._rng = self.episode_key(index)
        frame = conversions.resize_lanczos(observation_rgb(observation), self.settings.image_size,
                                           backend=self.resize_backend)
        frames, pad_mask = self._history.push(frame)
        self._rng, key = self._jax.random.split(self._rng)
        return {"image_primary": frames[None], "pad_mask": pad_mask[None]}, self._task, key  # octo 1.0's keys

    def infer(self, request: tuple[dict, Any, Any]) -> np.ndarray:
        """The model's normalised action chunk for one request, shape (action_horizon, 7)."""
        observation, task, key = request
        return self._checked(np.asarray(self.model.sample_actions(observation, task, rng=key), dtype=np.float64)[0])

    def infer_batch(self, requests: Sequence[tuple[dict, Any, Any]]) -> list[np.ndarray]:
        """``infer`` for many requests in one computation: ``sample_actions`` vmapped over the requests, so each
        gets the noise of its own episode's PRNG key, as alone."""
        if len(requests) == 1:
            return [self.infer(requests[0])]
        jax = self._jax
        stack = lambda *leaves: np.stack([np.asarray(leaf) for leaf in leaves])  # noqa: E731
        observations = jax.tree_util.tree_map(stack, *[r[0] for r in requests])
        tasks = jax.tree_util.tree_map(stack, *[r[1] for r in requests])
        keys = jax.numpy.stack([r[2] for r in requests])
        if self._sample_batch is None:
            self._sample_batch = jax.jit(jax.vmap(lambda o, t, k: self.model.sample_actions(o, t, rng=k)))
        chunks = np.asarray(self._sample_batch(observations, tasks, keys), dtype=np.float64)[:, 0]
        return [self._checked(chunk) for chunk in chunks]

    def _checked(self, chunk: np.ndarray) -> np.ndarray:
        expected = (self.settings.action_horizon, 7)
        if chunk.shape != expected:
            raise PolicyError(f"Octo predicted a chunk of shape {chunk.shape}, expected {expected}")
        return chunk

    def finish(self, chunk: np.ndarray) -> np.ndarray:
        normalized = self._ensembler.add(chunk) if self.settings.ensemble > 1 else chunk[0]
        raw = conversions.unnormalize_mean_std(normalized, self.action_mean, self.action_std)
        return self.scaled_action(raw[:3], euler_xyz_to_axis_angle(*raw[3:6]), self._gripper.step(raw[6]))

    def close(self) -> None:
        self.model = None

    def describe(self) -> dict[str, Any]:
        record = super().describe()
        record.update(
            {
                "checkpoint_source": self.source,
                "unnorm_key": self.settings.unnorm_key,
                "resize_backend": conversions.LANCZOS_DESCRIPTIONS[self.resize_backend],
                "rng": self.settings.rng,
                "octo_api": OCTO_SOURCE,
            }
        )
        return record


def _advance_key(jax: Any, key: Any, splits: int) -> Any:
    """``key`` after ``splits`` steps of ``key, _ = jax.random.split(key)``."""
    if splits == 0:
        return key
    return jax.lax.fori_loop(0, splits, lambda _, k: jax.random.split(k)[0], key)


def check_octo_1_0_api(model_class: Any) -> None:
    """Refuse an octo whose ``sample_actions`` is not octo 1.0's (1.5 takes ``timestep_pad_mask``)."""
    import inspect

    try:
        parameters = inspect.signature(model_class.sample_actions).parameters
    except (AttributeError, TypeError, ValueError) as exc:
        raise PolicyUnavailable(f"the installed octo has no usable OctoModel.sample_actions ({one_line(exc)})") from exc
    if "pad_mask" not in parameters or "timestep_pad_mask" in parameters:
        found = "octo 1.5 (sample_actions takes timestep_pad_mask)" if "timestep_pad_mask" in parameters else (
            f"sample_actions({', '.join(parameters)})")
        raise PolicyUnavailable(
            f"the installed octo is {found}, but the Octo adapter follows {OCTO_SOURCE}, as SimplerEnv does: "
            f"build its environment with `bash scripts/setup_policy_env.sh octo`"
        )


def check_octo_1_0_checkpoint(model: Any, checkpoint: str) -> None:
    """Refuse a checkpoint whose example batch is not octo 1.0's (observations with a ``pad_mask``)."""
    try:
        observation_keys = set(model.example_batch["observation"])
    except (AttributeError, KeyError, TypeError) as exc:
        raise PolicyError(f"Octo checkpoint {checkpoint!r} has no example batch of observations ({one_line(exc)})") from exc
    if "pad_mask" not in observation_keys:
        hint = " (an octo 1.5 checkpoint: its observations have timestep_pad_mask)" if (
            "timestep_pad_mask" in observation_keys) else ""
        raise PolicyUnavailable(
            f"Octo checkpoint {checkpoint!r} is not an octo 1.0 checkpoint{hint}: the adapter follows {OCTO_SOURCE} "
            f"and its checkpoints rail-berkeley/octo-base and rail-berkeley/octo-small"
        )
