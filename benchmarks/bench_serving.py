"""Policy calls per second through `ood-bench serve` with the tiny OpenVLA: 1, 2 and 4 clients, batched and not.

    .venv-openvla/bin/python benchmarks/bench_serving.py [--calls 40] [--clients 1 2 4] [--rounds 3]

Builds the tiny OpenVLA-architecture model of the tests (tests/policies/tiny_openvla: 4x4 image patches into a
32-layer Llama, as deep as OpenVLA's Llama-2-7B but 8 wide, with OpenVLA's 32064-token vocabulary, float32 on the
CPU) in a temporary folder and serves it with the real command (`ood-bench serve`): one server with
--max-batch 1 and one with --max-batch 4 (--max-wait-ms: the server's default), both up at once. Each client
runs in its own process (as runner workers do), all starting together: reset, then ``--calls`` acts on
640x512 frames that change every step; the clients alternate two instructions of different token lengths ("pick
coke can", "pick pear"), as a suite's targets do. Calls per second = all clients' calls / the time from the
first call to the last reply; the two servers are measured in turn, ``--rounds`` times, and the median is reported, so that
a machine shared with other work loads both alike. The actions every client got from the batching server are
compared with those it got from the one-at-a-time server, and the batching server's forward passes by batch
size are reported (what it prints when stopped). Like the real model, the tiny one costs about the same per
forward pass whatever the batch size (its layers' sequential passes dominate, not their arithmetic), so the
ratio shows what batching saves. Prints a markdown table and one JSON object.
"""

import argparse
import json
import multiprocessing
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from ood_bench.policies.batching import DEFAULT_MAX_WAIT_MS

REPO = Path(__file__).resolve().parents[1]
TESTS = REPO / "tests" / "policies"
TOKEN = "bench-token"


def frame(client: int, step: int) -> np.ndarray:
    y, x = np.mgrid[0:512, 0:640]
    phase = 0.7 * client + 0.3 * step
    channels = [np.sin(x / (40 + 7 * c) + y / (55 + 5 * c) + phase * (c + 1)) for c in range(3)]
    return ((np.stack(channels, axis=-1) + 1) * 127.5).astype(np.uint8)


def client_main(uri, client, calls, barrier, queue):
    from ood_bench.policies.serving.client import RemotePolicy

    frames = [frame(client, step) for step in range(calls)]
    remote = RemotePolicy(uri, token=TOKEN)
    instruction = ["pick coke can", "pick pear"][client % 2]
    remote.reset(instruction)
    barrier.wait()
    start = time.perf_counter()
    actions = [remote.act({"rgb": f, "instruction": instruction, "step": step}) for step, f in enumerate(frames)]
    end = time.perf_counter()
    remote.close()
    queue.put((client, start, end, np.stack(actions)))


class Server:
    def __init__(self, policies: Path, max_batch: int, max_wait_ms: float):
        # one torch thread: on a 2-core machine shared with the clients, more threads only contend
        env = {**os.environ, "OOD_BENCH_POLICY_DIR": str(policies), "OOD_BENCH_TOKEN": TOKEN, "OMP_NUM_THREADS": "1"}
        command = [str(Path(sys.executable).parent / "ood-bench"), "serve", "--policy", "tiny-openvla", "--port", "0",
                   "--max-batch", str(max_batch), "--max-wait-ms", str(max_wait_ms)]
        self.log = policies.parent / f"serve-{max_batch}.log"  # stderr (warnings) to a file: a pipe could fill up
        with self.log.open("w") as log:
            self.proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=log, text=True, env=env)
        line, deadline = "", time.monotonic() + 300
        while "remote://" not in line:
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"ood-bench serve did not start: {self.log.read_text()[-2000:]}")
            if select.select([self.proc.stdout], [], [], 1.0)[0]:
                line = self.proc.stdout.readline()
        self.uri = line.split()[-1]

    def close(self) -> str:
        """Stop the server as Ctrl-C does; returns what it printed on stopping (its forward passes)."""
        self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        return next((line.removeprefix("stopped: ") for line in out.splitlines() if line.startswith("stopped: ")), "")


def measure(uri: str, clients: int, calls: int) -> tuple[float, dict]:
    context = multiprocessing.get_context("spawn")
    barrier, queue = context.Barrier(clients), context.Queue()
    procs = [context.Process(target=client_main, args=(uri, i, calls, barrier, queue)) for i in range(clients)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=900) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    start, end = min(r[1] for r in results), max(r[2] for r in results)
    return clients * calls / (end - start), {r[0]: r[3] for r in results}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--calls", type=int, default=40, help="acts per client")
    parser.add_argument("--clients", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--max-batch", type=int, default=4)
    parser.add_argument("--max-wait-ms", type=float, default=DEFAULT_MAX_WAIT_MS)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    sys.path.insert(0, str(TESTS))
    from tiny_openvla.build import build

    rows, equal = [], True
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        checkpoint = build(folder / "tiny-openvla")
        config = yaml.safe_load((REPO / "policies" / "openvla.yaml").read_text())
        config.update(name="tiny-openvla", display_name="Tiny OpenVLA", checkpoint=str(checkpoint), device="cpu",
                      dtype="float32", attn_implementation="eager")
        (folder / "policies").mkdir()
        (folder / "policies" / "tiny-openvla.yaml").write_text(yaml.safe_dump(config))
        actions = {}
        servers = {max_batch: Server(folder / "policies", max_batch, args.max_wait_ms) for max_batch in (1, args.max_batch)}
        try:
            for server in servers.values():
                measure(server.uri, 1, 3)  # warm-up
            for clients in args.clients:
                rates = {max_batch: [] for max_batch in servers}
                for _ in range(args.rounds):
                    for max_batch, server in servers.items():
                        rate, actions[max_batch, clients] = measure(server.uri, clients, args.calls)
                        rates[max_batch].append(rate)
                for max_batch, values in rates.items():
                    rows.append(dict(max_batch=max_batch, clients=clients, calls_per_s=round(float(np.median(values)), 1),
                                     rounds=[round(v, 1) for v in values],
                                     load=" ".join(f"{x:.2f}" for x in os.getloadavg())))
                    print(f"# max_batch {max_batch}, {clients} clients: {rows[-1]['rounds']} calls/s", file=sys.stderr,
                          flush=True)
        finally:
            served = {max_batch: server.close() for max_batch, server in servers.items()}
        worst = 0.0
        for clients in args.clients:
            for client, got in actions[args.max_batch, clients].items():
                worst = max(worst, float(np.abs(got - actions[1, clients][client]).max()))
        equal = worst <= 1e-5
    rate = {(r["max_batch"], r["clients"]): r["calls_per_s"] for r in rows}
    print(f"tiny OpenVLA served on {os.cpu_count()} CPUs, {args.calls} acts per client, --max-wait-ms "
          f"{args.max_wait_ms:g}; batched actions equal the unbatched ones: {equal} (largest difference {worst:.1e})\n")
    print(f"| clients | --max-batch 1 (calls/s) | --max-batch {args.max_batch} (calls/s) | ratio | load |")
    print("|---|---|---|---|---|")
    for clients in args.clients:
        one, many = rate[1, clients], rate[args.max_batch, clients]
        load = next(r["load"] for r in rows if r["clients"] == clients and r["max_batch"] == args.max_batch)
        print(f"| {clients} | {one} | {many} | {many / one:.2f} | {load} |")
    print(f"\n--max-batch {args.max_batch} server, over the whole run: {served[args.max_batch]}")
    print(json.dumps(dict(rows=rows, actions_equal=equal, largest_difference=worst, served=served)))


if __name__ == "__main__":
    main()
