"""The env's costs: build, reset, one control step physics only and rendered, one scripted episode; and, side
by side in the same run, SIMPLER's physics-only control step on the same actions.

    .venv/bin/python benchmarks/bench_env.py [--episodes 3] [--simpler-python PYTHON]

The scripted oracle runs ``--episodes`` coke-can episodes (spread over the 300, every orientation), each to the
horizon (its termination switched off), in a physics-only env (what `ood-bench run` gives it:
``obs_mode="state_dict"``), every control step timed (171 substeps at 513 Hz, the controllers' planning, contacts
as the grasp makes them); then the same episodes with the overhead camera rendered and green-screened at every
step. ``--simpler-python`` names the interpreter of
an environment with SimplerEnv's ManiSkill2_real2sim (SAPIEN 2, ``MS2_REAL2SIM_ASSET_DIR`` set), which replays
the oracle's actions of those episodes in SIMPLER's own env, physics only (``benchmarks/simpler_step.py``), so
the two control steps are measured on the same motions, on the same machine, in one run. Prints one JSON object.
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
HERE = Path(__file__).resolve().parent


class TimedSteps:
    """Wraps an env's ``step`` to keep the seconds of every call, and the actions it was given."""

    def __init__(self, env):
        self.env, self.seconds, self.actions = env, [], []
        self._step = env.step
        env.step = self

    def __call__(self, action):
        start = time.perf_counter()
        out = self._step(action)
        self.seconds.append(time.perf_counter() - start)
        self.actions.append([float(a) for a in action])
        return out

    def take(self):
        seconds, actions, self.seconds, self.actions = self.seconds, self.actions, [], []
        return seconds, actions


def mean_ms(values) -> float:
    return round(1000 * statistics.fmean(values), 1)


def run_episodes(env, episodes, policy, rollout):
    """Per episode: (outcome, step seconds, actions)."""
    timer = TimedSteps(env)
    out = []
    for episode in episodes:
        outcome = rollout(env, policy, episode)
        out.append((outcome, *timer.take()))
    return out


def simpler_steps(python: str, episodes, actions, protocol) -> list[list[float]]:
    job = {"sim_freq": protocol.sim_freq, "control_freq": protocol.control_freq,
           "episodes": [{"orientation": e.spec.orientation, "xy": list(e.spec.target.xy), "actions": a}
                        for e, a in zip(episodes, actions)]}
    proc = subprocess.run([python, str(HERE / "simpler_step.py")], input=json.dumps(job), capture_output=True,
                          text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    if proc.returncode != 0:
        raise SystemExit(f"SIMPLER's env failed: {proc.stderr[-2000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    return [e["step_s"] for e in result["episodes"]], sorted({e["renderer"] for e in result["episodes"]})


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--simpler-python", help="python of an environment with SimplerEnv's ManiSkill2_real2sim")
    args = parser.parse_args()
    from ood_bench.benchmark import protocol, suites
    from ood_bench.policies import make_policy
    from ood_bench.run.rollout import IMAGE_OBS_MODE, STATE_OBS_MODE, make_env, rollout

    coke_can = suites.episodes("coke_can")
    episodes = [coke_can[round(i * len(coke_can) / args.episodes)] for i in range(args.episodes)]
    benchmark = protocol.default()
    policy = make_policy("scripted", terminate_after_hold_steps=None)  # every episode to the horizon (80 steps)
    load_before = os.getloadavg()

    start = time.perf_counter()
    env = make_env(benchmark, STATE_OBS_MODE)
    build_state_s = time.perf_counter() - start
    physics = run_episodes(env, episodes, policy, rollout)
    env.close()

    start = time.perf_counter()
    env = make_env(benchmark, IMAGE_OBS_MODE)
    build_image_s = time.perf_counter() - start
    resets = []
    for episode in episodes:
        start = time.perf_counter()
        env.reset(options={"episode": episode.spec})
        resets.append(time.perf_counter() - start)
    rendered = run_episodes(env, episodes, policy, rollout)
    env.close()

    steps_physics = [s for _, seconds, _ in physics for s in seconds]
    steps_rendered = [s for _, seconds, _ in rendered for s in seconds]
    out = dict(
        machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        load_before=[round(x, 2) for x in load_before],
        episodes=[e.id for e in episodes],
        build_env_physics_only_s=round(build_state_s, 2), build_env_rendered_s=round(build_image_s, 2),
        reset_s=round(statistics.fmean(resets), 3),
        control_step_physics_only_ms=mean_ms(steps_physics),
        control_step_rendered_ms=mean_ms(steps_rendered),
        episode_physics_only_s=round(statistics.fmean(o["seconds"] for o, _, _ in physics), 2),
        episode_rendered_s=round(statistics.fmean(o["seconds"] for o, _, _ in rendered), 2),
        scripted_successes=[sum(o["success"] for o, _, _ in runs) for runs in (physics, rendered)],
        outcomes_identical=[o["success"] for o, _, _ in physics] == [o["success"] for o, _, _ in rendered]
        and [a for _, _, a in physics] == [a for _, _, a in rendered],
    )
    if args.simpler_python:
        simpler, renderers = simpler_steps(args.simpler_python, episodes, [a for _, _, a in physics], benchmark)
        simpler_ms = mean_ms([s for steps in simpler for s in steps])
        out.update(simpler_control_step_physics_only_ms=simpler_ms, simpler_renderer=renderers,
                   physics_only_vs_simpler=round(out["control_step_physics_only_ms"] / simpler_ms, 2))
    out["load_after"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
