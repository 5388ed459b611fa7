"""SimplerEnv's env API over ood-bench's suites, for evaluation loops written against SimplerEnv.

    import ood_bench.simpler as simpler_env          # instead of `import simpler_env`

    env = simpler_env.make("google_robot_pick_pear_distractor")
    obs, info = env.reset(options={"obj_init_options": {"episode_id": 17}})   # distractor/pear/017
    instruction = env.get_language_instruction()
    image = simpler_env.get_image_from_maniskill2_obs_dict(env, obs)          # uint8 (512, 640, 3)
    obs, reward, done, truncated, info = env.step(np.concatenate([world_vector, rot_axangle, gripper]))

``make(task_name, **kwargs)`` takes SimplerEnv's Google-robot pick-coke-can task names and one per OOD target and
suite (``ENVIRONMENTS``; ``ood-bench list tasks``); ``tasks.py`` says how a reset's options choose an episode and
``env.py`` what the env observes and returns. Importing this package needs no simulator; ``make`` builds one.
"""

from __future__ import annotations

from .tasks import SimplerTaskError, Task, task, tasks

ENVIRONMENTS = list(tasks())
# make()'s keyword arguments, as simpler_env.make passes them on to its env
MAKE_KWARGS = ("obs_mode", "robot", "urdf_version", "sim_freq", "control_freq", "max_episode_steps", "control_mode",
               "prepackaged_config", "render_mode")


def make(task_name: str, **kwargs):
    """The env of ``task_name`` with SimplerEnv's API (``env.SimplerCompatEnv``); ``kwargs`` as SimplerEnv's make
    takes them (``urdf_version`` for the robot texture of ``init_xy`` resets, ``max_episode_steps``, ...)."""
    chosen = task(task_name)
    unknown = sorted(set(kwargs) - set(MAKE_KWARGS))
    if unknown:
        raise SimplerTaskError(f"make() does not take {', '.join(unknown)} here (the scene is SIMPLER's visual "
                               f"matching); it takes {', '.join(MAKE_KWARGS)}")
    from .env import SimplerCompatEnv

    return SimplerCompatEnv(chosen, **kwargs)


def get_image_from_maniskill2_obs_dict(env, obs, camera_name: str | None = None):
    """The camera image of an observation, as SimplerEnv's helper of that name finds it: the Google robot's
    ``overhead_camera`` unless ``camera_name`` says otherwise."""
    if camera_name is None:
        if "google_robot" not in getattr(env, "robot_uid", ""):
            raise SimplerTaskError(f"no default camera for robot {getattr(env, 'robot_uid', None)!r}")
        camera_name = "overhead_camera"
    return obs["image"][camera_name]["rgb"]


__all__ = ["ENVIRONMENTS", "SimplerTaskError", "Task", "get_image_from_maniskill2_obs_dict", "make", "task", "tasks"]
