"""An env with SimplerEnv's API over ood-bench's episodes: an evaluation loop written for SimplerEnv runs unchanged.

``ood_bench.simpler.make(task)`` returns a ``SimplerCompatEnv``: a ``PickEnv`` (the same scene, physics, control
and metrics as ``ood-bench run``) behind the API of the env ``simpler_env.make(task)`` returns:

- ``reset(seed=None, options=None) -> (obs, info)``: ``options`` as SimplerEnv's (``obj_init_options`` with
  ``episode_id`` or ``init_xy``, ``robot_init_options``; ``tasks.py`` says which episode each selects). The robot
  stands where SIMPLER's visual matching puts it; ``robot_init_options`` that say otherwise are refused.
- ``step(action) -> (obs, reward, terminated, truncated, info)`` with the 7-D action SimplerEnv's evaluator
  concatenates (world_vector, rot_axangle, gripper); ``terminated`` is ``info["success"]`` (SimplerEnv's
  ``get_done``; its loop does not stop there), ``truncated`` comes at the task's horizon (SimplerEnv's TimeLimit);
  ``info`` has SimplerEnv's keys: ``elapsed_steps``, ``is_grasped``, ``consecutive_grasp``, ``lifted_object``,
  ``lifted_object_significantly``, ``success`` and ``episode_stats`` (``n_lift_significant``, ``consec_grasp``,
  ``grasped``), as Python values.
- the observation: ``obs["image"]["overhead_camera"]["rgb"]``, uint8 (512, 640, 3), green-screened with SIMPLER's
  photo (the image ``ood-bench run`` gives a policy), ``obs["camera_param"]["overhead_camera"]`` (``extrinsic_cv``,
  ``cam2world_gl``, ``intrinsic_cv``), ``obs["agent"]`` (``qpos``, ``qvel``, ``base_pose``) and
  ``obs["extra"]["tcp_pose"]`` (world frame). No depth or segmentation is rendered. ``obs_mode="state_dict"``
  leaves out the image (physics only).
- ``robot_uid`` (``"google_robot_static"``, so SimplerEnv's ``get_image_from_maniskill2_obs_dict`` finds the
  overhead camera), ``get_language_instruction()``, ``is_final_subtask()`` (always True: picking is one subtask)
  and ``advance_to_next_subtask()`` (raises, as SimplerEnv's single-subtask envs do).

Beyond SimplerEnv's API: ``episode`` (the running ``EpisodeSpec``), ``privileged_state()`` (``PickEnv``'s, for
a privileged policy such as the scripted oracle) and ``pick_env`` (the ``PickEnv`` itself).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import gymnasium as gym
import numpy as np

from ..benchmark import protocol
from ..benchmark.records import IMAGE_OBS_MODE, STATE_OBS_MODE
from ..sim.env import PickEnv
from ..sim.robot import BASE_POSE, CAMERA_UID, CONTROL_MODE
from .tasks import SimplerTaskError, Task, robot_texture_of

ROBOT_UID = "google_robot_static"  # SimplerEnv's name of the Google robot on its static base
OBS_MODES = {"rgbd": IMAGE_OBS_MODE, "state_dict": STATE_OBS_MODE}
INFO_FLAGS = ("is_grasped", "consecutive_grasp", "lifted_object", "lifted_object_significantly", "success")


def _pose7(pose) -> np.ndarray:
    return np.concatenate([pose.p, pose.q]).astype(np.float32)


class SimplerCompatEnv(gym.Env):
    """SimplerEnv's env API for one task (``tasks.Task``); see the module's docstring."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, task: Task, obs_mode: Any = "rgbd", robot: str = ROBOT_UID, urdf_version: str | None = None,
                 sim_freq: int | None = None, control_freq: int | None = None, max_episode_steps: int | None = None,
                 control_mode: str = CONTROL_MODE, prepackaged_config: bool = True, render_mode: str | None = None):
        if isinstance(obs_mode, (tuple, list)) and len(obs_mode) == 1:  # simpler_env.make passes ("rgbd",)
            obs_mode = obs_mode[0]
        if obs_mode not in OBS_MODES:
            raise SimplerTaskError(f"obs_mode {obs_mode!r}: this env observes {' or '.join(OBS_MODES)}")
        if robot != ROBOT_UID or control_mode != CONTROL_MODE or not prepackaged_config:
            raise SimplerTaskError(f"this benchmark is SIMPLER's visual-matching set-up: robot {ROBOT_UID!r}, "
                                   f"control_mode {CONTROL_MODE!r}, prepackaged_config True")
        self.task, self.robot_uid, self.control_mode, self.render_mode = task, robot, control_mode, render_mode
        self.obs_mode = obs_mode
        self.robot_texture = robot_texture_of(urdf_version)
        changes = {k: v for k, v in dict(sim_freq=sim_freq, control_freq=control_freq,
                                         max_episode_steps=max_episode_steps).items() if v is not None}
        try:
            self.protocol = protocol.resolve(changes, source="make() keyword arguments")
        except protocol.ProtocolError as exc:
            raise SimplerTaskError(str(exc)) from None
        self.pick_env = PickEnv(obs_mode=OBS_MODES[obs_mode], sim_config=dict(sim_freq=self.protocol.sim_freq,
                                                                              control_freq=self.protocol.control_freq))
        self.action_space = self.pick_env.single_action_space
        self._next_episode = 0  # a bare reset's episode
        self._elapsed_steps = 0
        self.episode = self.pick_env.episode
        self.episode_id, self.task_episode_id = "", None

    # -- SimplerEnv's API ------------------------------------------------------------------------

    @property
    def sim_freq(self) -> int:
        return self.protocol.sim_freq

    @property
    def control_freq(self) -> int:
        return self.protocol.control_freq

    @property
    def max_episode_steps(self) -> int:
        return self.protocol.max_episode_steps

    @property
    def elapsed_steps(self) -> int:
        return self._elapsed_steps

    def reset(self, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        _check_robot(options.get("robot_init_options"))
        chooses = {"episode_id", "init_xy"} & set(options.get("obj_init_options") or {})
        spec, episode, index = self.task.select(options, self.robot_texture, self._next_episode)
        if not chooses:
            self._next_episode += 1
        obs, _ = self.pick_env.reset(seed=seed, options={"episode": spec})
        self._elapsed_steps = 0
        self.episode, self.episode_id, self.task_episode_id = spec, episode.id if episode else "", index
        info = dict(episode_id=self.episode_id, task_episode_id=index, model_id=spec.target.object_id,
                    obj_init_xy=list(spec.target.xy), orientation=spec.orientation,
                    urdf_version="" if spec.robot_texture == "none" else spec.robot_texture,
                    distractor_model_ids=[d.object_id for d in spec.distractors])
        return self._observation(obs), info

    def step(self, action):
        try:
            action = np.asarray(action, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise SimplerTaskError(f"step() takes a numeric 7-D action, got {type(action).__name__}") from None
        if action.shape != (7,):
            raise SimplerTaskError(f"step() takes the 7-D action [world_vector, rot_axangle, gripper], got shape "
                                   f"{action.shape}")
        obs, _, _, _, raw = self.pick_env.step(action)
        self._elapsed_steps += 1
        info = _simpler_info(raw, self._elapsed_steps)
        truncated = self._elapsed_steps >= self.max_episode_steps
        return self._observation(obs), float(info["success"]), bool(info["success"]), truncated, info

    def get_language_instruction(self, **kwargs) -> str:
        return self.pick_env.get_language_instruction()

    def is_final_subtask(self) -> bool:
        return True

    def advance_to_next_subtask(self):
        raise NotImplementedError("a pick task has one subtask: is_final_subtask() is always True")

    def render(self) -> np.ndarray:
        """The overhead frame as the policy sees it, uint8 (512, 640, 3)."""
        return np.asarray(self.pick_env.render_rgb_array()[0].cpu())

    def close(self) -> None:
        self.pick_env.close()

    # -- ood-bench's additions -------------------------------------------------------------------

    def privileged_state(self) -> dict:
        """The simulator's state a privileged policy reads (``PickEnv.privileged_state``)."""
        return self.pick_env.privileged_state()

    def _observation(self, obs: dict) -> dict:
        agent = self.pick_env.agent
        out = {"agent": {"qpos": _numpy(obs["agent"]["qpos"]), "qvel": _numpy(obs["agent"]["qvel"]),
                         "base_pose": _pose7(agent.base_pose())},
               "extra": {"tcp_pose": _pose7(agent.tcp.pose.sp)}}
        if obs.get("sensor_data"):
            out["camera_param"] = {CAMERA_UID: {k: _numpy(v) for k, v in obs["sensor_param"][CAMERA_UID].items()}}
            out["image"] = {CAMERA_UID: {"rgb": self.pick_env.overhead_rgb(obs)}}
        return out


def _numpy(value) -> np.ndarray:
    """One env's value of a ManiSkill tensor (batch of 1) as numpy."""
    array = value.cpu().numpy() if hasattr(value, "cpu") else np.asarray(value)
    return array[0] if array.ndim and array.shape[0] == 1 else array


def _scalar(value):
    return value.item() if hasattr(value, "item") else value


def _simpler_info(raw: dict, elapsed_steps: int) -> dict:
    """SimplerEnv's info of a step from PickEnv's (the same metrics, as Python values)."""
    stats = raw.get("episode_stats", {})
    info = {"elapsed_steps": elapsed_steps, **{k: bool(_scalar(raw[k])) for k in INFO_FLAGS}}
    info["episode_stats"] = OrderedDict(n_lift_significant=int(_scalar(stats["n_lift_significant"])),
                                        consec_grasp=bool(_scalar(stats["consec_grasp"])),
                                        grasped=bool(_scalar(stats["grasped"])))
    return info


def _same(value, expected: np.ndarray) -> bool:
    try:
        value = np.ravel(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError):
        return False
    return value.shape == expected.shape and bool(np.allclose(value, expected, atol=1e-6))


def _check_robot(options: dict | None) -> None:
    """``robot_init_options`` may only restate SIMPLER's visual-matching start (x, y and the base's quaternion)."""
    options = dict(options or {})
    unknown = set(options) - {"init_xy", "init_rot_quat"}
    expected = {"init_xy": np.asarray(BASE_POSE.p[:2]), "init_rot_quat": np.asarray(BASE_POSE.q)}
    wrong = [k for k in expected if k in options and not _same(options[k], expected[k])]
    if unknown or wrong:
        raise SimplerTaskError(f"robot_init_options: the robot stands where SIMPLER's visual matching puts it, init_xy "
                               f"{expected['init_xy'].round(4).tolist()}, init_rot_quat {expected['init_rot_quat'].tolist()} "
                               f"(got {', '.join(f'{k}={options[k]!r}' for k in sorted(unknown) + wrong)})")
