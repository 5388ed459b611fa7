"""Seconds per episode and episodes per minute of `ood-bench run` with --workers 1 and --workers 2, side by side.

    .venv/bin/python benchmarks/bench_workers.py [--episodes 6] [--suite ood]

Runs the scripted policy on the same slice of episodes twice (fresh run folders in a temporary
directory), timing the whole command including env construction, and prints one JSON object.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--suite", default="ood")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    out = {"suite": args.suite, "episodes": args.episodes, "runs": {}}
    with tempfile.TemporaryDirectory() as results:
        for workers in args.workers:
            t = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "ood_bench.cli", "run", "--suite", args.suite, "--limit",
                                   str(args.episodes), "--workers", str(workers), "--results-dir", results, "--run-name",
                                   f"w{workers}", "--quiet"], capture_output=True, text=True)
            seconds = time.perf_counter() - t
            if proc.returncode != 0:
                raise SystemExit(proc.stderr)
            out["runs"][f"workers_{workers}"] = dict(
                wall_s=round(seconds, 1), seconds_per_episode=round(seconds / args.episodes, 2),
                episodes_per_minute=round(60 * args.episodes / seconds, 2), summary=proc.stdout.strip())
    one = out["runs"].get("workers_1")
    if one:
        for key, run in out["runs"].items():
            run["speedup_vs_1"] = round(one["wall_s"] / run["wall_s"], 2)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
