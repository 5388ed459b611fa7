"""RT-1-X adapter: a TF SavedModel run as a tf-agents policy, as SimplerEnv's ``RT1Inference``.

Per episode: a zero observation from the policy's time-step spec, a fresh policy state (the
model's frame history lives in it), one dummy action to trace the graph, and the instruction's
512-d Universal Sentence Encoder (large, v5) embedding. Per step: resize-with-pad to 320x256,
one ``policy.action`` call, and the raw outputs straight to the env (no unnormalisation on the
Google robot): world_vector, rotation_delta as a rotation vector, gripper_closedness_action in
[-1, 1] after the 1e-2 small-action filter. ``terminate_episode[0] > 0`` ends the episode.

The policy is called with a batch dimension of its own (``batch_time_steps=False``): one episode is a batch of
one, and ``infer_batch`` (a server gathering its connections' requests) stacks the episodes' observations and
concatenates their policy states (each episode's frame history) into one ``policy.action`` call, then gives
each episode its row of the actions and of the new state.

tensorflow, tensorflow_hub and tf_agents are imported in the constructor, not at module import.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import conversions
from ..base import PolicyError, PolicyUnavailable, observation_rgb, one_line
from ..extras import require
from ..settings import LearnedSettings, check_choice, check_learned, check_number, check_text
from .learned import LearnedPolicy


@dataclass(frozen=True)
class RT1XSettings(LearnedSettings):
    language_encoder: str = "https://tfhub.dev/google/universal-sentence-encoder-large/5"
    gripper_deadband: float = 1e-2

    def __post_init__(self) -> None:
        check_learned(self, resize=("bilinear_pad",), gripper=("raw",))
        check_text("language_encoder", self.language_encoder)
        check_number("gripper_deadband", self.gripper_deadband)
        check_choice("history", self.history, (1,))  # one frame per call; the model keeps its own
        check_choice("ensemble", self.ensemble, (1,))


class RT1XPolicy(LearnedPolicy):
    """RT-1 / RT-1-X from a SavedModel directory, e.g. ``rt_1_x_tf_trained_for_002272480_step``."""

    settings_class = RT1XSettings
    label = "RT-1-X"
    extra = "rt1"
    hub_prefix = None  # a local SavedModel directory only
    checkpoint_hint = "download it from the Open X-Embodiment release (see SimplerEnv's README)"

    def __init__(self, config: Mapping[str, Any]) -> None:
        super().__init__(config)
        self._tf = require("tensorflow", policy=self.label, extra=self.extra)
        hub = require("tensorflow_hub", policy=self.label, extra=self.extra)
        py_tf_eager_policy = require("tf_agents.policies.py_tf_eager_policy", policy=self.label, extra=self.extra)
        self._specs = require("tf_agents.specs", policy=self.label, extra=self.extra)
        self._time_step = require("tf_agents.trajectories.time_step", policy=self.label, extra=self.extra)

        self.source = self.checkpoint_source()
        try:
            self._tfa_policy = py_tf_eager_policy.SavedModelPyTFEagerPolicy(
                model_path=self.source, load_specs_from_pbtxt=True, use_tf_function=True, batch_time_steps=False
            )
        except Exception as exc:  # TF raises OSError, ValueError or its own OpError subclasses
            raise PolicyUnavailable(
                f"cannot load RT-1-X SavedModel at {self.source!r} ({type(exc).__name__}: {one_line(exc)[:300]}): "
                f"pass --checkpoint PATH to an unpacked checkpoint directory"
            ) from exc
        try:
            self._embed = hub.load(self.settings.language_encoder)
        except Exception as exc:  # network or cache failure inside tensorflow_hub
            raise PolicyUnavailable(
                f"cannot load the language encoder {self.settings.language_encoder!r} "
                f"({type(exc).__name__}: {one_line(exc)[:200]}): set language_encoder to a local copy "
                f"of universal-sentence-encoder-large/5 or pre-fill TFHUB_CACHE_DIR"
            ) from exc
        self._new_episode_state()

    def _new_episode_state(self) -> None:
        self._observation: dict[str, Any] | None = None
        self._policy_state = None
        self._embedding = None
        self._terminate = False

    # Protocol --------------------------------------------------------------------------------

    def reset(self, instruction: str) -> None:
        spec = self._tfa_policy.time_step_spec.observation
        self._observation = self._specs.zero_spec_nest(self._specs.from_spec(spec))
        self._policy_state = self._tfa_policy.get_initial_state(batch_size=1)
        # one action on the zero observation traces the graph, as SimplerEnv does on every reset
        self._tfa_policy.action(self._transitions([self._observation]), self._policy_state)
        self._embedding = np.asarray(self._embed([instruction])[0])
        self._terminate = False
        self._instruction = instruction

    def _transitions(self, observations: Sequence[dict]) -> Any:
        """One time step of a batch of observations (a batch of one for one episode)."""
        batch = self._tf.nest.map_structure(lambda *leaves: np.stack([np.asarray(x) for x in leaves]), *observations)
        size = len(observations)
        return self._time_step.transition(batch, reward=np.zeros(size, dtype=np.float32),
                                          discount=np.ones(size, dtype=np.float32))

    def prepare(self, observation: Mapping[str, Any]) -> tuple[dict, Any]:
        """This step's observation (SimplerEnv's resized frame and the instruction's embedding) and policy state."""
        self._follow_instruction(observation)
        self._observation["image"] = conversions.resize_with_pad(observation_rgb(observation), self.settings.image_size)
        self._observation["natural_language_embedding"] = self._embedding
        return dict(self._observation), self._policy_state

    def infer(self, request: tuple[dict, Any]) -> tuple[dict, Any]:
        return self.infer_batch([request])[0]

    def infer_batch(self, requests: Sequence[tuple[dict, Any]]) -> list[tuple[dict, Any]]:
        """The raw outputs and the new policy state of each request, from one ``policy.action`` call."""
        tf = self._tf
        states = tf.nest.map_structure(lambda *parts: tf.concat(parts, axis=0), *[state for _, state in requests])
        step = self._tfa_policy.action(self._transitions([observation for observation, _ in requests]), states)
        outputs = []
        for row in range(len(requests)):
            action = {key: np.asarray(value[row], dtype=np.float64).reshape(-1) for key, value in step.action.items()}
            outputs.append((action, tf.nest.map_structure(lambda t, row=row: t[row:row + 1], step.state)))
        return outputs

    def finish(self, output: tuple[dict, Any]) -> np.ndarray:
        raw, self._policy_state = output
        missing = {"world_vector", "rotation_delta", "gripper_closedness_action", "terminate_episode"} - set(raw)
        if missing:
            raise PolicyError(f"RT-1-X output lacks {', '.join(sorted(missing))}")
        self._terminate = bool(raw["terminate_episode"][0] > 0)
        return self.scaled_action(
            raw["world_vector"],
            conversions.rt1_axis_angle(raw["rotation_delta"]),
            conversions.deadband(raw["gripper_closedness_action"][0], self.settings.gripper_deadband),
        )

    def should_terminate(self) -> bool:
        return self._terminate

    def close(self) -> None:
        self._tfa_policy = None
        self._embed = None

    def describe(self) -> dict[str, Any]:
        record = super().describe()
        record.update({"checkpoint_source": self.source, "language_encoder": self.settings.language_encoder})
        return record
