"""Per-step round trip of a policy behind `ood-bench serve`, beside the same policy called in-process.

    .venv/bin/python benchmarks/bench_remote.py [--steps 200] [--policy scripted] [--env-bin .venv/bin]

Starts ``ood-bench serve --policy NAME --port 0`` from ``--env-bin`` (e.g. ``.venv-openvla/bin`` with
``OOD_BENCH_POLICY_DIR`` pointing at a config), sends ``--steps`` observations shaped like the runner's
(a 512x640x3 uint8 frame, the prompt, the step, the privileged state) through ``remote://127.0.0.1:PORT``
and times each ``act``; then times the same policy built in this process. The difference is the cost of
serving: serialisation, the loopback WebSocket and the server's dispatch. Prints one JSON object.
"""

import argparse
import json
import os
import select
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

from ood_bench.policies import make_policy

REPO = Path(__file__).resolve().parents[1]


def observation(step: int, rng: np.random.Generator) -> dict:
    state = {
        "tcp_pose_at_base": rng.normal(size=7).astype(np.float32),
        "target_pose_at_base": np.array([0.5, 0.0, 0.05, 1.0, 0.0, 0.0, 0.0], dtype=np.float32),
        "target_pose": np.array([-0.2, 0.2, 0.9, 1.0, 0.0, 0.0, 0.0], dtype=np.float32),
        "target_half_extents": np.array([0.03, 0.03, 0.05], dtype=np.float32),
        "target_height_after_settle": np.float32(0.92),
        "finger_qpos": np.zeros(2, dtype=np.float32),
        "base_pose": np.array([0.35, 0.2, 0.079, 0.0, 0.0, 0.0, 1.0], dtype=np.float32),
    }
    rgb = rng.integers(0, 256, (512, 640, 3), dtype=np.uint8)
    return {"rgb": rgb, "instruction": "pick coke can", "step": step, "episode_index": 0, "state": state}


def time_steps(policy, steps: int) -> list[float]:
    rng = np.random.default_rng(0)
    observations = [observation(step % 80, rng) for step in range(min(steps, 20))]
    seconds = []
    for step in range(steps):
        if step % 80 == 0:
            policy.reset("pick coke can")
        obs = observations[step % len(observations)]
        started = time.perf_counter()
        policy.act({**obs, "step": step % 80})
        seconds.append(time.perf_counter() - started)
    return seconds[5:]  # the first calls warm up (tracing, allocation)


def summary(seconds: list[float]) -> dict:
    ms = sorted(1000 * s for s in seconds)
    return {"median_ms": round(statistics.median(ms), 2), "p90_ms": round(ms[int(0.9 * len(ms))], 2),
            "mean_ms": round(statistics.fmean(ms), 2), "steps": len(ms)}


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--policy", default="scripted")
    parser.add_argument("--env-bin", default=str(REPO / ".venv" / "bin"), help="bin/ of the environment that serves")
    parser.add_argument("--local", action="store_true", help="also time the policy in this process")
    args = parser.parse_args()
    server = subprocess.Popen([str(Path(args.env_bin) / "ood-bench"), "serve", "--policy", args.policy, "--port", "0"],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=REPO, env=os.environ)
    try:
        line = ""
        deadline = time.monotonic() + 300
        while "remote://" not in line:
            if server.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"ood-bench serve did not start ({line!r})")
            if select.select([server.stdout], [], [], 1.0)[0]:
                line = server.stdout.readline()
        uri = line.split()[-1]
        remote = make_policy(uri)
        out = {"policy": args.policy, "served_from": args.env_bin, "remote": summary(time_steps(remote, args.steps))}
        remote.close()
    finally:
        server.terminate()
        server.wait(timeout=30)
    if args.local:
        out["in_process"] = summary(time_steps(make_policy(args.policy), args.steps))
        out["serving_overhead_median_ms"] = round(out["remote"]["median_ms"] - out["in_process"]["median_ms"], 2)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
