"""SimplerEnv's evaluation loop, written against its documented env and inference APIs, and the scripted oracle
behind SimplerEnv's inference interface: what tests/test_simpler_api.py drives ``ood_bench.simpler`` with.

``simpler_episode`` is the body of SimplerEnv's ``run_maniskill2_eval_single_episode`` (and of its
``simple_inference_visual_matching_prepackaged_envs.py``): reset with options, the instruction from the env, the
image from ``obs["image"]["overhead_camera"]["rgb"]``, ``model.step(image, task_description)``, the action dict
concatenated into the env's action, ``terminate_episode`` ending the episode after its step unless a subtask is
left, until then or the time limit truncates it. It returns what ``ood-bench run`` records of an episode,
read from SimplerEnv's ``info``.
"""

from __future__ import annotations

import numpy as np

from ood_bench.policies import make_policy


class SimplerStyleOracle:
    """The scripted oracle with SimplerEnv's inference interface (``reset(task_description)``,
    ``step(image, task_description) -> (raw_action, action)``).

    The oracle reads the simulator's privileged state, not the image, so it is given the env at construction and
    reads ``env.privileged_state()`` at every step, as ``ood-bench run`` hands it ``observation["state"]``. The
    image SimplerEnv's loop passes is checked to be SimplerEnv's (uint8 512 x 640 x 3 RGB) and kept, so a test can
    see that the loop's image path ran.
    """

    def __init__(self, env, **settings):
        self.env = env
        self.oracle = make_policy("scripted", **settings)
        self.images = 0

    def reset(self, task_description):
        self.oracle.reset(task_description)
        self.step_index = 0

    def step(self, image, task_description=None):
        assert isinstance(image, np.ndarray) and image.dtype == np.uint8 and image.shape == (512, 640, 3), image
        self.images += 1
        observation = {"instruction": task_description, "step": self.step_index, "state": self.env.privileged_state()}
        raw_action = self.oracle.act(observation)
        self.step_index += 1
        action = {"world_vector": raw_action[:3], "rot_axangle": raw_action[3:6], "gripper": raw_action[6:7],
                  "terminate_episode": np.array([1.0 if self.oracle.should_terminate() else 0.0])}
        return raw_action, action


def simpler_episode(env, model, reset_options: dict) -> dict:
    """One episode of SimplerEnv's loop; the outcome fields ``ood-bench run`` records (success at the last step,
    grasped / consecutive grasp at any step, lifted at the last step, significant lifts, steps)."""
    obs, reset_info = env.reset(options=reset_options)
    is_final_subtask = env.is_final_subtask()
    task_description = env.get_language_instruction()
    model.reset(task_description)
    image = obs["image"]["overhead_camera"]["rgb"]
    predicted_terminated, truncated, timestep, info = False, False, 0, {}
    while not (predicted_terminated or truncated):
        raw_action, action = model.step(image, task_description)
        predicted_terminated = bool(action["terminate_episode"][0] > 0)
        if predicted_terminated and not is_final_subtask:
            predicted_terminated = False
            env.advance_to_next_subtask()
        obs, reward, done, truncated, info = env.step(
            np.concatenate([action["world_vector"], action["rot_axangle"], action["gripper"]]))
        task_description = env.get_language_instruction()
        is_final_subtask = env.is_final_subtask()
        image = obs["image"]["overhead_camera"]["rgb"]
        timestep += 1
    stats = info["episode_stats"]
    return dict(episode_id=reset_info["episode_id"], success=bool(info["success"]), grasped=bool(stats["grasped"]),
                consecutive_grasp=bool(stats["consec_grasp"]), lifted=bool(info["lifted_object"]),
                n_lift_significant=int(stats["n_lift_significant"]), steps=timestep, done=bool(done))
