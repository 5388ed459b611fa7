"""Octo adapter (octo-base, octo-small), as SimplerEnv's ``OctoInference`` for the Google robot.

Per step: resize to 256x256 (Lanczos), push into a 2-frame history with its pad mask, sample a
chunk of 4 normalised actions with a fresh PRNG key, ensemble the chunks of the last 4 steps
(uniform average), unnormalise with the mean/std of ``dataset_statistics[unnorm_key]`` on all 7
dims, turn the Euler rotation into a rotation vector and the gripper into SimplerEnv's relative
sticky gripper command.

PRNG: ``PRNGKey(seed)`` split 5 times (SimplerEnv does this to match Octo's server), then one
split per step. SimplerEnv creates the key once per process, so its sampling noise depends on
how many episodes ran before; with ``rng_per_episode: true`` (the default here) the key is
rebuilt at every ``reset``, which makes each episode reproducible on its own, in any order.

jax and octo are imported in the constructor, not at module import.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import conversions
from .base import PolicyError, PolicyUnavailable, observation_rgb, one_line
from .extras import require
from .learned import LearnedPolicy
from .settings import (
    check_choice,
    LearnedSettings,
    check_learned,
    check_number,
    check_positive_int,
    check_text,
)

RNG_PRESPLITS = 5  # SimplerEnv splits the initial key 5 times "to match octo server's inference seeds"


@dataclass(frozen=True)
class OctoSettings(LearnedSettings):
    unnorm_key: str
    sticky_repeat: int = 15
    ensemble_temperature: float = 0.0
    action_horizon: int = 4
    seed: int = 0
    rng_per_episode: bool = True

    def __post_init__(self) -> None:
        check_learned(self, resize=("lanczos",), gripper=("sticky_relative",))
        check_text("unnorm_key", self.unnorm_key)
        check_positive_int("sticky_repeat", self.sticky_repeat)
        check_positive_int("history", self.history)
        check_positive_int("action_horizon", self.action_horizon)
        # ensemble 1 executes the first action of each chunk; otherwise it must span the chunk
        check_choice("ensemble", self.ensemble, (1, self.action_horizon))
        check_number("ensemble_temperature", self.ensemble_temperature)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        check_choice("rng_per_episode", self.rng_per_episode, (True, False))


class OctoPolicy(LearnedPolicy):
    """An Octo checkpoint (``OctoModel.load_pretrained``) driven like SimplerEnv drives it."""

    settings_class = OctoSettings
    label = "Octo"
    extra = "octo"
    hub_prefix = "hf://"

    def __init__(self, config: Mapping[str, Any]) -> None:
        super().__init__(config)
        self._jax = require("jax", policy=self.label, extra=self.extra)
        octo_model = require("octo.model.octo_model", policy=self.label, extra=self.extra)
        self.source = self.checkpoint_source()
        try:
            self.model = octo_model.OctoModel.load_pretrained(self.source)
        except Exception as exc:  # hub errors (OSError), tf.io NotFoundError (an OpError), orbax errors
            raise PolicyUnavailable(
                f"cannot load Octo checkpoint {self.settings.checkpoint!r} ({type(exc).__name__}: "
                f"{one_line(exc)[:300]}): download it with `huggingface-cli download "
                f"{self.settings.checkpoint}` or pass --checkpoint PATH"
            ) from exc
        self.action_mean, self.action_std = self._action_statistics()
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
        self._task = None

    # Protocol --------------------------------------------------------------------------------

    def reset(self, instruction: str) -> None:
        self._instruction = instruction
        self._task = self.model.create_tasks(texts=[instruction])
        self._history.reset()
        self._ensembler.reset()
        self._gripper.reset()
        if self.settings.rng_per_episode:
            self._rng = self._initial_rng()

    def predict_chunk(self, rgb: np.ndarray) -> np.ndarray:
        """The model's normalised action chunk for this step, shape (action_horizon, 7)."""
        frames, pad_mask = self._history.push(conversions.resize_lanczos(rgb, self.settings.image_size))
        self._rng, key = self._jax.random.split(self._rng)
        observation = {"image_primary": frames[None], "timestep_pad_mask": pad_mask[None]}
        chunk = np.asarray(self.model.sample_actions(observation, self._task, rng=key), dtype=np.float64)[0]
        expected = (self.settings.action_horizon, 7)
        if chunk.shape != expected:
            raise PolicyError(f"Octo predicted a chunk of shape {chunk.shape}, expected {expected}")
        return chunk

    def act(self, observation: Mapping[str, Any]) -> np.ndarray:
        self._follow_instruction(observation)
        chunk = self.predict_chunk(observation_rgb(observation))
        normalized = self._ensembler.add(chunk) if self.settings.ensemble > 1 else chunk[0]
        raw = conversions.unnormalize_mean_std(normalized, self.action_mean, self.action_std)
        return self.scaled_action(raw[:3], conversions.euler_xyz_to_axis_angle(*raw[3:6]), self._gripper.step(raw[6]))

    def close(self) -> None:
        self.model = None

    def describe(self) -> dict[str, Any]:
        record = super().describe()
        record.update(
            {
                "checkpoint_source": self.source,
                "unnorm_key": self.settings.unnorm_key,
                "resize": "Pillow LANCZOS (SimplerEnv: tf lanczos3, antialias)",
                "rng_per_episode": self.settings.rng_per_episode,
            }
        )
        return record
