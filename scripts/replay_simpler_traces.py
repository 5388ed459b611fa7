"""Replay action sequences recorded in SIMPLER's own env here and report how far ours departs from it.

    .venv/bin/python scripts/replay_simpler_traces.py [--traces FILE] [--orientation horizontal ...]
                                                      [--limit N] [--no-probes] [--no-holds] [--json]
    .venv/bin/python scripts/replay_simpler_traces.py --push [--json]

Per group (the closing-on-nothing probes and each coke-can orientation): SIMPLER's and our success counts,
how many episodes get the same success label, how many hold the can at the last step where SIMPLER's does,
and the worst per-step TCP position / rotation, finger and object (while SIMPLER's is grasped) errors.
The validation set's holds (grasp, lift, hold still) also give how far the hand creeps per step while nothing
is commanded, ours and SIMPLER's.
With --json, one JSON object with the groups and every replay's errors.
With --push, the robot-free contact probe instead (``ood_bench/push_probe.py``): a heavy sphere pushes a lying
coke can at its bottom face as it was pushed in SIMPLER's env (``tests/data/simpler_push.json``); per case the
can's displacement and the turn of its axis, ours beside SIMPLER's.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main(argv=None) -> int:
    from ood_bench import fidelity

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--traces", default=None, help="recorded SIMPLER traces: a file, or reference (default) | validation from tests/data")
    parser.add_argument("--orientation", nargs="*", choices=sorted(fidelity.SIMPLER_ORIENTATIONS.values()),
                        help="only these coke-can orientations")
    parser.add_argument("--limit", type=int, default=None, help="at most N episodes per orientation")
    parser.add_argument("--no-probes", action="store_true", help="skip the closing-on-nothing probes")
    parser.add_argument("--no-holds", action="store_true", help="skip the grasp-lift-hold sequences (validation set)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    parser.add_argument("--push", action="store_true", help="run the robot-free push probe instead of the traces")
    args = parser.parse_args(argv)
    if args.limit is not None and args.limit < 1:
        parser.error("--limit must be at least 1")
    if args.push:
        return push(args.json)
    try:
        traces = fidelity.load_traces(args.traces)
    except (OSError, ValueError) as error:
        print(f"replay_simpler_traces: cannot read the traces: {error}", file=sys.stderr)
        return 2

    from ood_bench.env import PickEnv

    started = time.perf_counter()
    env = PickEnv(obs_mode="state_dict")
    replays = [] if args.no_probes else fidelity.replay_probes(env, traces)
    replays += fidelity.replay_episodes(env, traces, orientations=args.orientation, limit=args.limit)
    if not args.no_holds:
        replays += fidelity.replay_holds(env, traces, orientations=args.orientation, limit=args.limit)
    env.close()
    summaries = fidelity.summarise(replays, group_of=fidelity.group_of)
    if args.json:
        print(json.dumps({"groups": [s.as_dict() for s in summaries],
                          "replays": [{"name": r.name, "xy": r.xy, "simpler_success": r.simpler_success,
                                       "our_success": r.our_success, **r.errors()} for r in replays],
                          "seconds": round(time.perf_counter() - started, 1)}, indent=1))
        return 0
    print(fidelity.format_summaries(summaries))
    print(f"\n{len(replays)} replays in {time.perf_counter() - started:.0f} s")
    return 0


def push(as_json: bool) -> int:
    from ood_bench import push_probe
    from ood_bench.env import PickEnv

    reference = push_probe.load_push_reference()
    env = PickEnv(obs_mode="state_dict")
    ours = push_probe.push_lying_can(env, reference)
    env.close()
    rows = {name: {"ours": ours[name], "simpler": {k: case[k] for k in ("displacement_mm", "axis_yaw_deg")}}
            for name, case in reference["cases"].items()}
    if as_json:
        print(json.dumps(rows, indent=1))
        return 0
    print(f"{'case':14s} {'ours: displacement mm':>26s} {'yaw deg':>8s}   {'SIMPLER: displacement mm':>26s} {'yaw deg':>8s}")
    for name, row in rows.items():
        o, r = row["ours"], row["simpler"]
        print(f"{name:14s} {str(o['displacement_mm']):>26s} {o['axis_yaw_deg']:8.2f}   "
              f"{str(r['displacement_mm']):>26s} {r['axis_yaw_deg']:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
