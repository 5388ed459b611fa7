"""Where a physics-only control step's CPU time goes, part by part, on the scripted oracle's episodes.

    .venv/bin/python benchmarks/profile_step.py [--episodes 3] [--steps 40]
    PYTHONPATH=OTHER_CHECKOUT .venv/bin/python benchmarks/profile_step.py   # the same for another checkout

Runs ``--episodes`` coke-can episodes (spread over the 300) for ``--steps`` control steps each with the oracle's
actions, in a physics-only env, and times in CPU seconds (what a shared machine distorts least) every part of a
control step: PhysX's steps (171 a control step), the controllers' per-substep work, the passive-force
compensation, the controllers' planning at the action (IK, ruckig), the contacts and metrics after the step, the
observation, and the rest (ManiSkill's step and loop). Each part is timed by wrapping the method that does it on
the env's objects (built anew at every reset), so the numbers include a wrapper call each (under a microsecond).
Prints one JSON object: ms per control step for each part, and their sum against the step's own time.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
clock = time.thread_time


def timed(parts: dict, name: str, fn):
    def call(*args, **kwargs):
        start = clock()
        try:
            return fn(*args, **kwargs)
        finally:
            parts[name] = parts.get(name, 0.0) + clock() - start
    return call


def instrument(env, parts: dict) -> None:
    """Wrap the parts of a step on this reset's scene, agent and controllers."""
    agent, controller = env.agent, env.agent.controller
    env.scene.step = timed(parts, "physx_step", env.scene.step)
    controller.before_simulation_step = timed(parts, "controllers_per_substep", controller.before_simulation_step)
    agent.before_simulation_step = timed(parts, "agent_per_substep", agent.before_simulation_step)
    controller.set_action = timed(parts, "controllers_plan_at_action", controller.set_action)
    env._after_control_step = timed(parts, "contacts_and_metrics", env._after_control_step)
    env.get_obs = timed(parts, "observation", env.get_obs)


def profile(episodes, steps: int) -> dict:
    from ood_bench.benchmark import protocol
    from ood_bench.policies import make_policy
    from ood_bench.run.rollout import STATE_OBS_MODE, make_env

    env = make_env(protocol.default(), STATE_OBS_MODE)
    policy = make_policy("scripted", terminate_after_hold_steps=None)
    totals, count = {}, 0
    for episode in episodes:
        env.reset(options={"episode": episode.spec})
        policy.reset(episode.prompt)
        parts = {}
        instrument(env, parts)
        for step in range(steps):
            action = policy.act(dict(instruction=episode.prompt, step=step, episode_index=episode.grid_index,
                                     state=env.privileged_state()))
            start = clock()
            env.step(action)
            parts["step"] = parts.get("step", 0.0) + clock() - start
        for name, seconds in parts.items():
            totals[name] = totals.get(name, 0.0) + seconds
        count += steps
    env.close()
    ms = {name: 1000 * seconds / count for name, seconds in totals.items()}
    # the agent's per-substep call holds the controllers' and the passive force (compute and set)
    ms["passive_force"] = ms.pop("agent_per_substep") - ms["controllers_per_substep"]
    ms["rest"] = ms["step"] - sum(v for k, v in ms.items() if k != "step")
    return {name: round(value, 2) for name, value in ms.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--steps", type=int, default=40)
    args = parser.parse_args()
    import ood_bench
    from ood_bench.benchmark import suites

    coke_can = suites.episodes("coke_can")
    episodes = [coke_can[round(i * len(coke_can) / args.episodes)] for i in range(args.episodes)]
    load_before = os.getloadavg()
    ms = profile(episodes, args.steps)
    print(json.dumps(dict(checkout=os.path.dirname(os.path.dirname(ood_bench.__file__)),
                          episodes=[e.id for e in episodes], steps_each=args.steps, cpu_ms_per_control_step=ms,
                          load_before=[round(x, 2) for x in load_before],
                          load_after=[round(x, 2) for x in os.getloadavg()]), indent=1))


if __name__ == "__main__":
    main()
