"""The env's costs: build, reset, one control step physics only and rendered, one scripted episode; and, side
by side in the same run, SIMPLER's physics-only control step on the same actions.

    .venv/bin/python benchmarks/bench_env.py [--episodes 3] [--simpler-python PYTHON] [--no-rendered]

The scripted oracle runs ``--episodes`` coke-can episodes (spread over the 300, every orientation), each to the
horizon (its termination switched off), in a physics-only env (what `ood-bench run` gives it:
``obs_mode="state_dict"``), every control step timed (171 substeps at 513 Hz, the controllers' planning, contacts
as the grasp makes them); then the same episodes with the overhead camera rendered and green-screened at every
step. ``--simpler-python`` names the interpreter of
an environment with SimplerEnv's ManiSkill2_real2sim (SAPIEN 2, ``MS2_REAL2SIM_ASSET_DIR`` set), which replays
the oracle's actions of those episodes in SIMPLER's own env, physics only (``benchmarks/simpler_step.py``), so
the two control steps are measured on the same motions, on the same machine, in one run, in wall and CPU seconds
(CPU seconds are what a loaded machine distorts least), with SIMPLER's reset (its scene already built, as its loop
resets between episodes) beside ours (a fresh scene, each part timed). Prints one JSON object.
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
    """Wraps an env's ``step`` to keep the seconds (wall and CPU) of every call, and the actions it was given."""

    def __init__(self, env):
        self.env, self.seconds, self.cpu, self.actions = env, [], [], []
        self._step = env.step
        env.step = self

    def __call__(self, action):
        start, start_cpu = time.perf_counter(), time.process_time()
        out = self._step(action)
        self.seconds.append(time.perf_counter() - start)
        self.cpu.append(time.process_time() - start_cpu)
        self.actions.append([float(a) for a in action])
        return out

    def take(self):
        out = self.seconds, self.cpu, self.actions
        self.seconds, self.cpu, self.actions = [], [], []
        return out


# the parts of a reset, by the env method that does each (ManiSkill's reset calls them in this order)
RESET_PARTS = {
    "_clear": "clear the last scene (ManiSkill's gc.collect)",
    "_setup_scene": "new PhysX and render scene",
    "_load_agent": "robot: URDF, articulation, controllers, IK model",
    "_load_scene": "table, floor, objects",
    "_load_lighting": "lights",
    "_setup_sensors": "camera",
    "_after_reconfigure": "segmentation ids, contact bodies, footprints",
    "_initialize_episode": "drop, settle (below) and place the robot",
    "get_obs": "first observation",
}


def time_reset_parts(env, episodes) -> tuple[dict, dict]:
    """Reset to each episode, timing every part (``RESET_PARTS``, the settle on its own): the median ms per part,
    wall and CPU."""
    from ood_bench.sim import settle

    times = {name: [] for name in [*RESET_PARTS, "settle", "total"]}

    def timed(name, fn):
        def call(*args, **kwargs):
            start, start_cpu = time.perf_counter(), time.process_time()
            try:
                return fn(*args, **kwargs)
            finally:
                times[name].append((time.perf_counter() - start, time.process_time() - start_cpu))
        return call

    originals = {name: getattr(env, name) for name in RESET_PARTS}
    drop_and_settle = settle.drop_and_settle
    for name, fn in originals.items():
        setattr(env, name, timed(name, fn))
    settle.drop_and_settle = timed("settle", drop_and_settle)
    try:
        for episode in episodes:
            timed("total", env.reset)(options={"episode": episode.spec})
    finally:
        settle.drop_and_settle = drop_and_settle
        for name in originals:
            delattr(env, name)
    return tuple({name: round(1000 * statistics.median(t[i] for t in v), 1) for name, v in times.items() if v}
                 for i in (0, 1))


def mean_ms(values) -> float:
    return round(1000 * statistics.fmean(values), 1)


def run_episodes(env, episodes, policy, rollout):
    """Per episode: (outcome, step seconds, actions)."""
    timer = TimedSteps(env)
    out = []
    for episode in episodes:
        outcome = rollout(env, policy, episode)
        seconds, cpu, actions = timer.take()
        out.append((outcome, seconds, actions, cpu))
    env.step = timer._step
    return out


def simpler_steps(python: str, episodes, actions, protocol) -> dict:
    job = {"sim_freq": protocol.sim_freq, "control_freq": protocol.control_freq,
           "episodes": [{"orientation": e.spec.orientation, "xy": list(e.spec.target.xy), "actions": a}
                        for e, a in zip(episodes, actions)]}
    proc = subprocess.run([python, str(HERE / "simpler_step.py")], input=json.dumps(job), capture_output=True,
                          text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    if proc.returncode != 0:
        raise SystemExit(f"SIMPLER's env failed: {proc.stderr[-2000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])["episodes"]
    out = {key: [s for e in result for s in e[key]] for key in ("step_s", "step_cpu_s")}
    out.update({key: [e[key] for e in result] for key in ("reset_s", "reset_cpu_s")})
    return dict(out, renderers=sorted({e["renderer"] for e in result}))


def physics_only(benchmark, episodes, policy, rollout, make_env, obs_mode) -> dict:
    """Build a physics-only env, time each part of a reset to every episode, then run the episodes timing steps."""
    start = time.perf_counter()
    env = make_env(benchmark, obs_mode)
    build_s = time.perf_counter() - start
    wall, cpu = time_reset_parts(env, episodes)
    runs = run_episodes(env, episodes, policy, rollout)
    env.close()
    return dict(build_s=build_s, reset_parts_ms=wall, reset_parts_cpu_ms=cpu, runs=runs)


def rendered(benchmark, episodes, policy, rollout, make_env, obs_mode) -> dict:
    start = time.perf_counter()
    env = make_env(benchmark, obs_mode)
    build_s = time.perf_counter() - start
    runs = run_episodes(env, episodes, policy, rollout)
    env.close()
    return dict(build_s=build_s, runs=runs)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--simpler-python", help="python of an environment with SimplerEnv's ManiSkill2_real2sim")
    parser.add_argument("--no-rendered", action="store_true", help="skip the rendered episodes")
    args = parser.parse_args()
    from ood_bench.benchmark import protocol, suites
    from ood_bench.policies import make_policy
    from ood_bench.run.rollout import IMAGE_OBS_MODE, STATE_OBS_MODE, make_env, rollout

    coke_can = suites.episodes("coke_can")
    episodes = [coke_can[round(i * len(coke_can) / args.episodes)] for i in range(args.episodes)]
    benchmark = protocol.default()
    policy = make_policy("scripted", terminate_after_hold_steps=None)  # every episode to the horizon (80 steps)
    load_before = os.getloadavg()
    physics = physics_only(benchmark, episodes, policy, rollout, make_env, STATE_OBS_MODE)
    runs = physics["runs"]
    out = dict(
        machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        load_before=[round(x, 2) for x in load_before],
        episodes=[e.id for e in episodes],
        build_env_physics_only_s=round(physics["build_s"], 2),
        reset_s=round(physics["reset_parts_ms"]["total"] / 1000, 3),
        reset_cpu_s=round(physics["reset_parts_cpu_ms"]["total"] / 1000, 3),
        reset_parts_ms={RESET_PARTS.get(k, k): v for k, v in physics["reset_parts_ms"].items()},
        reset_parts_cpu_ms={RESET_PARTS.get(k, k): v for k, v in physics["reset_parts_cpu_ms"].items()},
        control_step_physics_only_ms=mean_ms([s for _, seconds, _, _ in runs for s in seconds]),
        control_step_physics_only_cpu_ms=mean_ms([s for _, _, _, cpu in runs for s in cpu]),
        episode_physics_only_s=round(statistics.fmean(o["seconds"] for o, _, _, _ in runs), 2),
        scripted_successes=sum(o["success"] for o, _, _, _ in runs),
    )
    if not args.no_rendered:
        shown = rendered(benchmark, episodes, policy, rollout, make_env, IMAGE_OBS_MODE)
        out.update(
            build_env_rendered_s=round(shown["build_s"], 2),
            control_step_rendered_ms=mean_ms([s for _, seconds, _, _ in shown["runs"] for s in seconds]),
            episode_rendered_s=round(statistics.fmean(o["seconds"] for o, _, _, _ in shown["runs"]), 2),
            outcomes_identical=[(o["success"], a) for o, _, a, _ in runs]
            == [(o["success"], a) for o, _, a, _ in shown["runs"]],
        )
    if args.simpler_python:
        simpler = simpler_steps(args.simpler_python, episodes, [a for _, _, a, _ in runs], benchmark)
        out.update(simpler_control_step_physics_only_ms=mean_ms(simpler["step_s"]),
                   simpler_control_step_physics_only_cpu_ms=mean_ms(simpler["step_cpu_s"]),
                   simpler_reset_s=round(statistics.median(simpler["reset_s"]), 3),
                   simpler_reset_cpu_s=round(statistics.median(simpler["reset_cpu_s"]), 3),
                   simpler_renderer=simpler["renderers"])
        ratios = dict(physics_only_vs_simpler=("control_step_physics_only_ms", "simpler_control_step_physics_only_ms"),
                      physics_only_vs_simpler_cpu=("control_step_physics_only_cpu_ms",
                                                   "simpler_control_step_physics_only_cpu_ms"),
                      reset_vs_simpler=("reset_s", "simpler_reset_s"),
                      reset_vs_simpler_cpu=("reset_cpu_s", "simpler_reset_cpu_s"))
        out.update({name: round(out[ours] / out[theirs], 2) for name, (ours, theirs) in ratios.items()})
    out["load_after"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
