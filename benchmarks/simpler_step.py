"""SIMPLER's physics-only control step, timed on given actions; run by bench_env.py --simpler-python PYTHON.

Runs in an environment with SimplerEnv's ManiSkill2_real2sim (SAPIEN 2) and its assets
(``MS2_REAL2SIM_ASSET_DIR``), not in ood-bench's. Reads from stdin
``{"sim_freq": 513, "control_freq": 3, "episodes": [{"orientation": "horizontal", "xy": [x, y], "actions": [...]}]}``
and replays each episode's actions in SIMPLER's Google-robot pick-coke-can env (``GraspSingleOpenedCokeCanInScene-v0``,
the static robot at (0.35, 0.20) facing -x, SIMPLER's planner controllers, the box table of its
``dummy_tabletop`` scene, ``obs_mode="state_dict"``: nothing rendered), timing every ``env.step``. Prints one
JSON object: per episode the seconds (wall and CPU) of every step and of a reset that settles the object again in the
scene already built, as SimplerEnv's loop resets between episodes.
"""

import json
import sys
import time

import gymnasium as gym
import mani_skill2_real2sim.envs  # noqa: F401 - registers SIMPLER's envs
import numpy as np

CONTROL_MODE = "arm_pd_ee_delta_pose_align_interpolate_by_planner_gripper_pd_joint_target_delta_pos_interpolate_by_planner"
ORIENTATION_FLAGS = {"horizontal": "lr_switch", "vertical": "laid_vertically", "standing": "upright"}  # SIMPLER's


def make_env(orientation: str, sim_freq: int, control_freq: int):
    kwargs = dict(obs_mode="state_dict", control_mode=CONTROL_MODE, robot="google_robot_static",
                  scene_name="dummy_tabletop", sim_freq=sim_freq, control_freq=control_freq, max_episode_steps=10**6,
                  **{ORIENTATION_FLAGS[orientation]: True})
    try:
        return gym.make("GraspSingleOpenedCokeCanInScene-v0", **kwargs), "sapien"
    except Exception:  # noqa: BLE001 - no usable Vulkan device: a copy that has renderer="none" still simulates
        return gym.make("GraspSingleOpenedCokeCanInScene-v0", renderer="none", **kwargs), "none"


def main():
    job = json.load(sys.stdin)
    out = {"episodes": []}
    for episode in job["episodes"]:
        env, renderer = make_env(episode["orientation"], job["sim_freq"], job["control_freq"])
        options = {"obj_init_options": {"init_xy": list(episode["xy"])},
                   "robot_init_options": {"init_xy": [0.35, 0.20], "init_rot_quat": [0, 0, 0, 1]}}
        try:
            env.reset(options=options)  # the first reset builds the scene (reconfigure)
            start, start_cpu = time.perf_counter(), time.process_time()
            env.reset(options=options)  # as SimplerEnv's loop resets between episodes: same scene, settled again
            reset_s, reset_cpu_s = time.perf_counter() - start, time.process_time() - start_cpu
            steps, cpu = [], []
            for action in episode["actions"]:
                start, start_cpu = time.perf_counter(), time.process_time()
                env.step(np.asarray(action, dtype=np.float64))
                steps.append(time.perf_counter() - start)
                cpu.append(time.process_time() - start_cpu)
        finally:
            env.close()
        out["episodes"].append({"orientation": episode["orientation"], "xy": episode["xy"], "step_s": steps,
                                "step_cpu_s": cpu, "reset_s": reset_s, "reset_cpu_s": reset_cpu_s,
                                "renderer": renderer})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
