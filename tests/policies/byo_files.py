"""Policy files a user would write, outside the repository: the texts the bring-your-own-policy tests put in a
temporary folder and run with ``--policy FILE:Class``."""

from __future__ import annotations

from pathlib import Path

# SimplerEnv's inference interface. Its actions follow the image (so an env that gave it another image would give
# other outcomes), it closes the gripper from its second step and predicts termination at step `terminate_at`.
SIMPLER_TOY = '''
import numpy as np


class ToyVLA:
    """A SimplerEnv-style toy model: it moves by the image's mean colour."""

    name = "toy-vla"
    display_name = "Toy VLA"

    def __init__(self, gain=0.05, terminate_at=3, saved_model_path="toy/none"):
        self.gain, self.terminate_at, self.saved_model_path = gain, terminate_at, saved_model_path

    def reset(self, task_description):
        self.task_description, self.t = task_description, 0

    def step(self, image, task_description=None):
        assert image.dtype == np.uint8 and image.shape == (512, 640, 3), (image.dtype, image.shape)
        self.t += 1
        mean = image.reshape(-1, 3).mean(axis=0) / 255.0
        raw_action = {"mean_rgb": mean, "task": task_description}
        action = {
            "world_vector": self.gain * (mean - 0.5),
            "rot_axangle": np.array([0.0, 0.0, self.gain * (mean[0] - mean[2])]),
            "gripper": np.array([1.0 if self.t > 1 else -1.0]),
            "terminate_episode": np.array([1.0 if self.t >= self.terminate_at else 0.0]),
        }
        return raw_action, action
'''

# ood-bench's own interface, with settings, a protocol deviation and a name of its own.
NATIVE_TOY = '''
import numpy as np

from ood_bench.policies import Policy


class Nudge(Policy):
    """A native toy policy: a constant nudge."""

    name = "nudge"
    protocol = {"sim_freq": 501}
    default_config = {"dx": 0.01}

    def reset(self, instruction):
        self._instruction = instruction

    def act(self, observation):
        return np.array([self.config["dx"], 0, 0, 0, 0, 0, 1.0])
'''

# Broken on purpose: the failures that must stop a run with one line.
BROKEN = '''
import numpy as np


class NoWorldVector:
    name = "no-world-vector"

    def reset(self, task_description):
        pass

    def step(self, image, task_description=None):
        return None, {"rot_axangle": np.zeros(3), "gripper": np.zeros(1), "terminate_episode": np.zeros(1)}


class WantsOtherImages:
    name = "wants-other-images"
    image_shape = (480, 640, 3)

    def reset(self, task_description):
        pass

    def step(self, image, task_description=None):
        raise AssertionError("never called: the image's shape is checked first")


class NeitherStepNorAct:
    def reset(self, task_description):
        pass

    def predict(self, image):
        return np.zeros(7)


class NeedsPath:
    def __init__(self, saved_model_path):
        self.saved_model_path = saved_model_path

    def reset(self, task_description):
        pass

    def step(self, image, task_description=None):
        return None, {"world_vector": np.zeros(3), "rot_axangle": np.zeros(3), "gripper": np.zeros(1),
                      "terminate_episode": np.zeros(1)}
'''


def write(folder: Path, text: str, name: str = "my_policy.py") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(text.lstrip())
    return path
