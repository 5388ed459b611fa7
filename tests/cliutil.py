"""Running the ood-bench command in a subprocess, as a user would."""

import os
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def ood_bench(*args, env=None, timeout=900, **kw) -> subprocess.CompletedProcess:
    full_env = {**os.environ, "PYTHONPATH": f"{TESTS}{os.pathsep}{os.environ.get('PYTHONPATH', '')}", **(env or {})}
    return subprocess.run([sys.executable, "-m", "ood_bench.cli", *map(str, args)], capture_output=True, text=True,
                          env=full_env, timeout=timeout, **kw)


def one_line_error(proc) -> str:
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("ood-bench: error: "), proc.stderr
    return lines[0]
