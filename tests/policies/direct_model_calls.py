"""Call a tiny test model through its framework alone, without ood-bench's adapter, on recorded frames.

    python direct_model_calls.py openvla CHECKPOINT PROMPT FRAMES.npz OUT.npz
    python direct_model_calls.py rt1 POLICY_DIR ENCODER_DIR PROMPT FRAMES.npz OUT.npz

Runs in the framework's environment (.venv-openvla, .venv-rt1) and writes the model's raw outputs per
frame, computed as SimplerEnv's wrappers compute them (their resize calls, their model calls), for
test_policy_envs.py to compare with the actions the served adapter returned. FRAMES.npz holds ``frames``,
uint8 (steps, 512, 640, 3).
"""

from __future__ import annotations

import sys

import numpy as np


def openvla(checkpoint: str, prompt: str, frames: np.ndarray) -> dict[str, np.ndarray]:
    import cv2
    import torch
    from PIL import Image
    from transformers import AutoModelForVision2Seq, AutoProcessor

    processor = AutoProcessor.from_pretrained(checkpoint, trust_remote_code=True)
    model = AutoModelForVision2Seq.from_pretrained(checkpoint, trust_remote_code=True, torch_dtype=torch.float32)
    model.eval()
    raw = []
    with torch.inference_mode():
        for frame in frames:
            image = Image.fromarray(cv2.resize(frame, (224, 224), interpolation=cv2.INTER_AREA))
            inputs = processor(prompt, image)
            raw.append(model.predict_action(**inputs, unnorm_key="fractal20220817_data", do_sample=False))
    return {"raw": np.asarray(raw, dtype=np.float64)}


def rt1(policy_dir: str, encoder_dir: str, prompt: str, frames: np.ndarray) -> dict[str, np.ndarray]:
    import tensorflow as tf
    import tensorflow_hub as hub
    from tf_agents import specs
    from tf_agents.policies import py_tf_eager_policy
    from tf_agents.trajectories import time_step as ts

    embedding = hub.load(encoder_dir)([prompt])[0]
    policy = py_tf_eager_policy.SavedModelPyTFEagerPolicy(model_path=policy_dir, load_specs_from_pbtxt=True,
                                                          use_tf_function=True)
    observation = specs.zero_spec_nest(specs.from_spec(policy.time_step_spec.observation))
    state = policy.get_initial_state(batch_size=1)
    outputs: dict[str, list] = {}
    for frame in frames:
        observation["image"] = tf.cast(tf.image.resize_with_pad(frame, target_width=320, target_height=256), tf.uint8)
        observation["natural_language_embedding"] = embedding
        step = policy.action(ts.transition(observation, reward=np.zeros((), dtype=np.float32)), state)
        state = step.state
        for key, value in step.action.items():
            outputs.setdefault(key, []).append(np.asarray(value))
    return {key: np.stack(values) for key, values in outputs.items()}


if __name__ == "__main__":
    kind, *args = sys.argv[1:]
    frames = np.load(args[-2])["frames"]
    result = openvla(args[0], args[1], frames) if kind == "openvla" else rt1(args[0], args[1], args[2], frames)
    np.savez(args[-1], **result)
