"""A few-parameter TF policy with RT-1-X's exact SavedModel signature, and a tiny language encoder.

Run in the RT-1-X environment (.venv-rt1: tensorflow, tf-agents): ``python tiny_rt1.py OUT`` writes
``OUT/policy`` (saved with tf-agents' ``PolicySaver``, as the Open X-Embodiment release was, with its
``policy_specs.pbtxt``) and ``OUT/encoder`` (a SavedModel that maps a batch of strings to 512-d vectors, in
place of the Universal Sentence Encoder, which cannot be downloaded here).

The specs are RT-1-X's: the observation has the 256x320 ``image``, the 512-d ``natural_language_embedding``,
the ``natural_language_instruction`` string and the Google robot's state fields; the action has
``world_vector``, ``rotation_delta``, ``gripper_closedness_action``, ``terminate_episode`` (one-hot, int32)
and the base displacement; the policy state is RT-1's 6-frame window (image, action tokens, step counters).
The "network" is arithmetic on the mean colour, the embedding and the step counter carried in the policy
state (so a caller that drops the state gets other actions):

    world_vector   = [0.2 * (R - 0.5), 0.5 * e[0], 0.002 * t]
    rotation_delta = [0.1 * (G - 0.5), -0.1 * (B - 0.5), 0.5 * e[1]]
    gripper        = clip(0.1 * (t - 10), -1, 1) (0 at t = 10: inside SimplerEnv's 1e-2 dead band)
    terminate      = [1, 0, 0] once t >= terminate_at, else [0, 1, 0]

with R, G, B the image's mean channels in [0, 1] and t the step count since the initial state.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import tensorflow as tf
from tf_agents.policies import policy_saver, tf_policy
from tf_agents.specs import tensor_spec
from tf_agents.trajectories import policy_step
from tf_agents.trajectories import time_step as ts

EMBEDDING = 512
WINDOW = 6


def _spec(shape, dtype, name):
    return tensor_spec.TensorSpec(shape, dtype, name=name)


def _bounded(shape, dtype, name, low, high):
    return tensor_spec.BoundedTensorSpec(shape, dtype, minimum=low, maximum=high, name=name)


OBSERVATION_SPEC = {
    "base_pose_tool_reached": _spec((7,), tf.float32, "base_pose_tool_reached"),
    "gripper_closed": _spec((1,), tf.float32, "gripper_closed"),
    "gripper_closedness_commanded": _spec((1,), tf.float32, "gripper_closedness_commanded"),
    "height_to_bottom": _spec((1,), tf.float32, "height_to_bottom"),
    "image": _spec((256, 320, 3), tf.uint8, "image"),
    "natural_language_embedding": _spec((EMBEDDING,), tf.float32, "natural_language_embedding"),
    "natural_language_instruction": _spec((), tf.string, "natural_language_instruction"),
    "orientation_box": _spec((2, 3), tf.float32, "orientation_box"),
    "orientation_start": _spec((4,), tf.float32, "orientation_in_camera_space"),
    "robot_orientation_positions_box": _spec((3, 3), tf.float32, "robot_orientation_positions_box"),
    "rotation_delta_to_go": _spec((3,), tf.float32, "rotation_delta_to_go"),
    "src_rotation": _spec((4,), tf.float32, "transform_camera_robot"),
    "vector_to_go": _spec((3,), tf.float32, "vector_to_go"),
    "workspace_bounds": _spec((3, 3), tf.float32, "workspace_bounds"),
}

ACTION_SPEC = {
    "base_displacement_vector": _bounded((2,), tf.float32, "base_displacement_vector", -1.0, 1.0),
    "base_displacement_vertical_rotation": _bounded((1,), tf.float32, "base_displacement_vertical_rotation",
                                                    -np.pi, np.pi),
    "gripper_closedness_action": _bounded((1,), tf.float32, "gripper_closedness_action", -1.0, 1.0),
    "rotation_delta": _bounded((3,), tf.float32, "rotation_delta", -np.pi / 2, np.pi / 2),
    "terminate_episode": _bounded((3,), tf.int32, "terminate_episode", 0, 1),
    "world_vector": _bounded((3,), tf.float32, "world_vector", -1.0, 1.0),
}

POLICY_STATE_SPEC = {
    "action_tokens": _spec((WINDOW, 11, 1, 1), tf.int32, "action_tokens"),
    "image": _spec((WINDOW, 256, 320, 3), tf.uint8, "image"),
    "step_num": _spec((1, 1, 1, 1), tf.int32, "step_num"),
    "t": _spec((1, 1, 1, 1), tf.int32, "t"),
}


class TinyRT1Policy(tf_policy.TFPolicy):
    def __init__(self, terminate_at: int = 1_000_000):
        self._terminate_at = int(terminate_at)
        super().__init__(
            ts.time_step_spec(OBSERVATION_SPEC),
            ACTION_SPEC,
            policy_state_spec=POLICY_STATE_SPEC,
        )

    def _distribution(self, time_step, policy_state):
        raise NotImplementedError("deterministic policy: use action()")

    def _action(self, time_step, policy_state, seed):
        observation = time_step.observation
        image = tf.cast(observation["image"], tf.float32) / 255.0  # (B, 256, 320, 3)
        colour = tf.reduce_mean(image, axis=[1, 2])  # (B, 3)
        embedding = observation["natural_language_embedding"]  # (B, 512)
        t = policy_state["t"][:, 0, 0, 0, 0]  # (B,)
        tf_t = tf.cast(t, tf.float32)
        batch = tf.shape(colour)[0]
        world_vector = tf.stack([0.2 * (colour[:, 0] - 0.5), 0.5 * embedding[:, 0], 0.002 * tf_t], axis=1)
        rotation_delta = tf.stack(
            [0.1 * (colour[:, 1] - 0.5), -0.1 * (colour[:, 2] - 0.5), 0.5 * embedding[:, 1]], axis=1)
        gripper = tf.clip_by_value(0.1 * (tf_t - 10.0), -1.0, 1.0)[:, None]
        terminate = tf.where((t >= self._terminate_at)[:, None], tf.constant([[1, 0, 0]], tf.int32),
                             tf.constant([[0, 1, 0]], tf.int32))
        action = {
            "base_displacement_vector": tf.zeros([batch, 2], tf.float32),
            "base_displacement_vertical_rotation": tf.zeros([batch, 1], tf.float32),
            "gripper_closedness_action": gripper,
            "rotation_delta": rotation_delta,
            "terminate_episode": terminate,
            "world_vector": world_vector,
        }
        frames = tf.concat([policy_state["image"][:, 1:], observation["image"][:, None]], axis=1)
        state = {
            "action_tokens": policy_state["action_tokens"],
            "image": frames,
            "step_num": policy_state["step_num"] + 1,
            "t": policy_state["t"] + 1,
        }
        return policy_step.PolicyStep(action, state, ())


class TinyEncoder(tf.Module):
    """Strings -> 512-d: a one-hot hash bucket of the text plus its length / 100 in dimension 1."""

    @tf.function(input_signature=[tf.TensorSpec([None], tf.string)])
    def __call__(self, texts):
        bucket = tf.strings.to_hash_bucket_fast(texts, EMBEDDING)
        length = tf.cast(tf.strings.length(texts), tf.float32) / 100.0
        return tf.one_hot(bucket, EMBEDDING) + tf.one_hot(tf.ones_like(bucket), EMBEDDING) * length[:, None]


def build(folder: Path, terminate_at: int = 1_000_000) -> tuple[Path, Path]:
    folder = Path(folder)
    policy_dir, encoder_dir = folder / "policy", folder / "encoder"
    saver = policy_saver.PolicySaver(TinyRT1Policy(terminate_at), batch_size=None)
    saver.save(str(policy_dir))
    tf.saved_model.save(TinyEncoder(), str(encoder_dir))
    return policy_dir, encoder_dir


if __name__ == "__main__":
    out = Path(sys.argv[1])
    build(out, terminate_at=int(sys.argv[2]) if len(sys.argv) > 2 else 1_000_000)
    print(out)
