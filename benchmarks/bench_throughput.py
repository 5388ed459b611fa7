"""Episodes per minute of the scripted OOD suite: serial, --workers 2 and --executor ray, each with and without
rendering, side by side in one run.

    .venv/bin/python benchmarks/bench_throughput.py [--episodes 8] [--configs serial workers2 ray]

(216 episodes each, ``--episodes 216``, measures the whole suite rather than extrapolating to it.)

Every configuration runs `ood-bench run` (the command a user runs, start-up included) on the same slice of the
OOD suite: ``--episodes`` ids spread evenly over its 216 (every target, setting and robot texture), physics
only (the scripted oracle's default) and with ``--render`` (the image rendered and green-screened at every
step, as before). From the records: the median seconds per episode (the first episode of every process also
pays the renderer's warm-up, some seconds for the first frame, so the mean would overstate the rate of a
short slice; use 8 episodes or more); the start-up (env build, Ray start, that warm-up) is the wall time less
the episodes at that rate per parallel env. The whole suite's time is extrapolated as start-up + 216
episodes at the measured rate, and the outcomes of the rendered and physics-only runs are compared episode by
episode. Prints a markdown table and, last, one JSON object. ``ray`` is ``--executor ray``: a local Ray
instance started by the run, one env actor per CPU of this machine (2 here).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SUITE_SIZE = 216
CONFIGS = {  # name -> (parallel envs, extra arguments)
    "serial": (1, []),
    "workers2": (2, ["--workers", "2"]),
    "ray": (2, ["--executor", "ray"]),
}
OUTCOME = ("success", "grasped", "consecutive_grasp", "lifted", "n_lift_significant", "steps", "error")


def slice_ids(count: int) -> list[str]:
    from ood_bench.benchmark import suites

    episodes = suites.episodes("ood")
    return [episodes[round(i * len(episodes) / count)].id for i in range(count)]


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def run(name: str, render: bool, ids: list[str], results: Path) -> dict:
    parallel, extra = CONFIGS[name]
    run_name = f"{name}{'_render' if render else ''}"
    load_before = load_average()
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "ood_bench.cli", "run", "--episodes", *ids, "--results-dir",
                           str(results), "--run-name", run_name, "--quiet", *extra, *(["--render"] if render else [])],
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{run_name}: {proc.stderr[-2000:]}")
    records = [json.loads(line) for line in (results / run_name / "records.jsonl").read_text().splitlines()]
    per_episode = statistics.median(r["seconds"] for r in records)
    startup = max(0.0, wall - len(records) * per_episode / parallel)
    suite = startup + SUITE_SIZE * per_episode / parallel
    return dict(config=name, render=render, obs_mode=records[0]["obs_mode"], episodes=len(records),
                wall_s=round(wall, 1), seconds_per_episode=round(per_episode, 2), startup_s=round(startup, 1),
                episodes_per_minute=round(60 * parallel / per_episode, 1),
                suite_minutes_extrapolated=round(suite / 60, 1), load_before=load_before, load_after=load_average(),
                outcomes={r["episode_id"]: [r[k] for k in OUTCOME] for r in records})


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--configs", nargs="+", choices=list(CONFIGS), default=list(CONFIGS))
    args = parser.parse_args()
    ids = slice_ids(args.episodes)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name in args.configs:
            for render in (False, True):
                rows.append(run(name, render, ids, Path(folder)))
                print(f"# {rows[-1]['config']} render={render}: {rows[-1]['wall_s']} s", file=sys.stderr, flush=True)
    same = all(row["outcomes"] == rows[0]["outcomes"] for row in rows)
    print(f"{args.episodes} OOD episodes ({', '.join(ids)}), {os.cpu_count()} CPUs; outcomes identical across "
          f"every configuration: {same}\n")
    print("| configuration | rendering | wall (s) | s/episode | start-up (s) | episodes/min | 216 episodes (min, "
          "extrapolated) | load before / after |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['config']} | {'every step' if r['render'] else 'physics only'} | {r['wall_s']} | "
              f"{r['seconds_per_episode']} | {r['startup_s']} | {r['episodes_per_minute']} | "
              f"{r['suite_minutes_extrapolated']} | {r['load_before']} / {r['load_after']} |")
    for r in rows:
        r.pop("outcomes")
    print(json.dumps(dict(episodes=ids, outcomes_identical=same, runs=rows)))


if __name__ == "__main__":
    main()
