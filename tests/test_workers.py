"""A worker process ends when the process that started it is killed (it would otherwise wait forever)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

from cliutil import TESTS
from proctools import running

PARENT = textwrap.dedent("""
    import multiprocessing, os, sys, time
    from ood_bench.run.executors import exit_with_parent

    def worker(watch, ready):
        if watch:
            exit_with_parent()
        open(ready, "w").close()
        time.sleep(120)

    if __name__ == "__main__":
        ready = sys.argv[2]
        child = multiprocessing.get_context("spawn").Process(target=worker, args=(sys.argv[1] == "watch", ready))
        child.start()
        while not os.path.exists(ready):
            time.sleep(0.05)
        print(child.pid, flush=True)
        time.sleep(120)
""")


def _orphan_survives(tmp_path, mode: str) -> bool:
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script), mode, str(tmp_path / "ready")], stdout=subprocess.PIPE,
                              text=True, env={**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS.parent), str(TESTS)])})
    child = int(parent.stdout.readline())
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 10
    while time.time() < deadline and running(child):
        time.sleep(0.1)
    alive = running(child)
    if alive:
        os.kill(child, signal.SIGKILL)
    return alive


def test_worker_exits_when_its_parent_is_killed(tmp_path):
    assert not _orphan_survives(tmp_path, "watch")


def test_without_the_watch_the_worker_outlives_its_parent(tmp_path):
    assert _orphan_survives(tmp_path, "plain")  # what the watch is for
