"""Episodes per minute of the scripted OOD suite: serial, every core (the default), every core but one, and
--executor ray, with and without rendering, side by side in one run; and how it scales.

    .venv/bin/python benchmarks/bench_throughput.py [--episodes 8] [--configs serial default ray] [--physics-only]
                                                    [--checkouts PATH ...] [--repeat N]

(216 episodes each, ``--episodes 216``, measures the whole suite rather than extrapolating to it.)

Every configuration runs `ood-bench run` (the command a user runs, start-up included) on the same slice of the
OOD suite: ``--episodes`` ids spread evenly over its 216 (every target, setting and robot texture), physics
only (the scripted oracle's default) and with ``--render`` (the image rendered and green-screened at every
step). ``default`` gives no ``--workers`` (one worker a core), ``all-cores`` says so, ``cores-1`` leaves one core for the driver, ``ray``
is ``--executor ray`` (a local Ray instance, one env actor per CPU). From the records: the median seconds per
episode (the first episode of every process also pays the renderer's warm-up, so the mean would overstate the
rate of a short slice; use 8 episodes or more); the start-up (env build, Ray start, that warm-up) is the wall time
less the episodes at that rate per parallel env. The whole suite's time is extrapolated as start-up + 216
episodes at the measured rate, and the outcomes of every run are compared episode by episode. ``--checkouts``
runs each configuration once per ood-bench checkout given (its path first on ``PYTHONPATH``, run from inside
it), one after the other, ``--repeat`` times (A B A B), for a before/after ratio on a shared machine. The scaling
table gives 1 and 2 workers as measured here and more as projected: one core each at the serial run's seconds per
episode plus its start-up.
Prints markdown tables and, last, one JSON object.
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
CORES = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
CONFIGS = {  # name -> (parallel envs, extra arguments)
    "serial": (1, ["--workers", "1"]),
    "default": (CORES, []),  # no --workers (a checkout before issue 26 runs 1 worker then)
    "all-cores": (CORES, ["--workers", str(CORES)]),
    "cores-1": (max(1, CORES - 1), ["--workers", str(max(1, CORES - 1))]),
    "ray": (CORES, ["--executor", "ray"]),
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


def checkout_environment(checkout: str | None) -> tuple[dict, str | None]:
    """The environment and working folder that make ``python -m ood_bench.cli`` import ``checkout``: its path first
    on PYTHONPATH, and run from inside it, since ``-m`` puts the working folder ahead of PYTHONPATH (run from
    another checkout, that one would be measured instead). Checked: exits if the import resolves elsewhere."""
    env = dict(os.environ)
    if not checkout:
        return env, None
    checkout = str(Path(checkout).resolve())
    env["PYTHONPATH"] = os.pathsep.join([checkout, *filter(None, [env.get("PYTHONPATH")])])
    found = subprocess.run([sys.executable, "-c", "import ood_bench; print(ood_bench.__file__)"], capture_output=True,
                           text=True, env=env, cwd=checkout).stdout.strip()
    if not found.startswith(checkout + os.sep):
        raise SystemExit(f"--checkouts {checkout}: ood_bench imports from {found or 'nowhere'}, not from the checkout")
    return env, checkout


def run(name: str, render: bool, ids: list[str], results: Path, checkout: str | None = None) -> dict:
    parallel, extra = CONFIGS[name]
    run_name = f"{name}{'_render' if render else ''}_{time.monotonic_ns()}"
    env, cwd = checkout_environment(checkout)
    load_before = load_average()
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "ood_bench.cli", "run", "--episodes", *ids, "--results-dir",
                           str(results), "--run-name", run_name, "--quiet", *extra, *(["--render"] if render else [])],
                          capture_output=True, text=True, env=env, cwd=cwd)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{run_name}: {proc.stderr[-2000:]}")
    records = [json.loads(line) for line in (results / run_name / "records.jsonl").read_text().splitlines()]
    per_episode = statistics.median(r["seconds"] for r in records)
    startup = max(0.0, wall - len(records) * per_episode / parallel)
    suite = startup + SUITE_SIZE * per_episode / parallel
    return dict(config=name, checkout=checkout, render=render, obs_mode=records[0]["obs_mode"], parallel=parallel,
                episodes=len(records), wall_s=round(wall, 1), seconds_per_episode=round(per_episode, 2),
                startup_s=round(startup, 1), episodes_per_minute=round(60 * len(records) / wall, 1),
                suite_minutes_extrapolated=round(suite / 60, 1), load_before=load_before, load_after=load_average(),
                outcomes={r["episode_id"]: [r[k] for k in OUTCOME] for r in records})


def scaling_rows(rows: list[dict], counts=(1, 2, 4, 8, 16, 32, 64)) -> list[dict]:
    """Episodes per minute and the 216-episode suite's minutes by worker count: measured where a physics-only run
    had that many envs, else projected from the serial run (or one with a core per env): one core per worker, its
    seconds per episode and start-up."""
    physics = [r for r in rows if not r["render"]]
    # the serial run's figures, else those of runs with one core per env
    serial = [r for r in physics if r["parallel"] == 1] or [r for r in physics if r["parallel"] <= CORES]
    if not serial:
        return []
    per_episode = statistics.median(r["seconds_per_episode"] for r in serial)
    startup = statistics.median(r["startup_s"] for r in serial)
    out = []
    for n in counts:
        measured = [r for r in physics if r["parallel"] == n and r["config"] != "ray"]
        if measured:
            wall = statistics.median(r["suite_minutes_extrapolated"] for r in measured)
            out.append(dict(workers=n, how="measured", suite_minutes=wall, episodes_per_minute=round(SUITE_SIZE / wall, 1)))
        else:
            minutes = (startup + SUITE_SIZE * per_episode / n) / 60
            out.append(dict(workers=n, how="projected", suite_minutes=round(minutes, 1),
                            episodes_per_minute=round(SUITE_SIZE / minutes, 1)))
    return out


def print_tables(ids, rows, same):
    print(f"{len(ids)} OOD episodes ({', '.join(ids)}), {CORES} usable cores; outcomes identical across every run: "
          f"{same}\n")
    print("| configuration | checkout | rendering | envs | wall (s) | s/episode | start-up (s) | episodes/min | "
          "216 episodes (min, extrapolated) | load before / after |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['config']} | {r['checkout'] or '-'} | {'every step' if r['render'] else 'physics only'} | "
              f"{r['parallel']} | {r['wall_s']} | {r['seconds_per_episode']} | {r['startup_s']} | "
              f"{r['episodes_per_minute']} | {r['suite_minutes_extrapolated']} | {r['load_before']} / {r['load_after']} |")
    for checkout in dict.fromkeys(r["checkout"] for r in rows):
        table = scaling_rows([r for r in rows if r["checkout"] == checkout])
        if table:
            print(f"\nScaling, physics only ({checkout or 'this checkout'}):\n\n| workers | | 216 episodes (min) | "
                  f"episodes/min |\n|---|---|---|---|")
            for t in table:
                print(f"| {t['workers']} | {t['how']} | {t['suite_minutes']} | {t['episodes_per_minute']} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--configs", nargs="+", choices=list(CONFIGS), default=["serial", "default", "ray"])
    parser.add_argument("--physics-only", action="store_true", help="no rendered runs")
    parser.add_argument("--checkouts", nargs="+", default=[None], help="ood-bench checkouts to run (A B A B)")
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args()
    ids = slice_ids(args.episodes)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeat):
            for name in args.configs:
                for render in (False,) if args.physics_only else (False, True):
                    for checkout in args.checkouts:
                        rows.append(run(name, render, ids, Path(folder), checkout))
                        print(f"# {name} {checkout or ''} render={render}: {rows[-1]['wall_s']} s", file=sys.stderr,
                              flush=True)
    same = all(row["outcomes"] == rows[0]["outcomes"] for row in rows)
    print_tables(ids, rows, same)
    for r in rows:
        r.pop("outcomes")
    print(json.dumps(dict(episodes=ids, outcomes_identical=same, runs=rows, scaling=scaling_rows(
        [r for r in rows if r["checkout"] == args.checkouts[-1]]))))


if __name__ == "__main__":
    main()
