"""Control steps per second (physics 171 substeps + overhead render + green screen) and seconds per episode.

    .venv/bin/python benchmarks/bench_env.py [--episodes 3]

Prints one JSON object: time to build the env, to reset (settle + first frame), per control step with and
without rendering, and per scripted episode (the benchmark's horizon).
"""

import argparse
import json
import os
import platform
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=3)
    args = parser.parse_args()
    from ood_bench import suites
    from ood_bench.env import PickEnv
    from ood_bench.policies import make_policy
    from ood_bench.rollout import rollout

    t = time.perf_counter()
    env = PickEnv()
    build_s = time.perf_counter() - t
    episodes = suites.filter_episodes(suites.episodes("all"), ids=None)[:: max(1, 516 // args.episodes)][: args.episodes]

    resets, steps_render, steps_state = [], [], []
    for e in episodes:
        t = time.perf_counter()
        env.reset(options={"episode": e.spec})
        resets.append(time.perf_counter() - t)
        for _ in range(10):
            t = time.perf_counter()
            env.step(np.zeros(7))
            steps_render.append(time.perf_counter() - t)
    state_env = PickEnv(obs_mode="state_dict")
    state_env.reset(options={"episode": episodes[0].spec})
    for _ in range(10):
        t = time.perf_counter()
        state_env.step(np.zeros(7))
        steps_state.append(time.perf_counter() - t)
    state_env.close()

    policy = make_policy("scripted")
    episode_s, successes = [], 0
    for e in episodes:
        out = rollout(env, policy, e)
        episode_s.append(out["seconds"])
        successes += out["success"]
    env.close()
    print(json.dumps(dict(
        machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        build_env_s=round(build_s, 2),
        reset_s=round(float(np.mean(resets)), 3),
        control_step_with_render_s=round(float(np.mean(steps_render)), 4),
        control_steps_per_s_with_render=round(1 / float(np.mean(steps_render)), 2),
        control_step_physics_only_s=round(float(np.mean(steps_state)), 4),
        seconds_per_episode=round(float(np.mean(episode_s)), 2),
        episodes=[e.id for e in episodes], scripted_successes=successes,
    ), indent=1))


if __name__ == "__main__":
    main()
