"""Shared fixtures. Tests marked ``slow`` build the simulator; they need the assets in the cache
(``ood-bench assets fetch --mirror ../shared/assets && ood-bench assets prepare``)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

OUTPUT_DIR = Path(__file__).resolve().parent.parent / "test-output"


@pytest.fixture(scope="session")
def output_dir() -> Path:
    """Where tests leave files for a person to look at (PNG observations)."""
    OUTPUT_DIR.mkdir(exist_ok=True)
    return OUTPUT_DIR


@pytest.fixture(scope="session")
def env():
    """One PickEnv shared by the slow tests (building one takes ~10 s)."""
    from ood_bench.sim.env import PickEnv

    e = PickEnv()
    yield e
    e.close()


@pytest.fixture(scope="session")
def clean_run(tmp_path_factory):
    """The shared selection (runkit.SLICE) run serially with the scripted oracle: the records others must equal."""
    from cliutil import ood_bench
    from runkit import run_cmd

    results = tmp_path_factory.mktemp("clean")
    proc = ood_bench(*run_cmd(results, "--run-name", "clean", "--workers", "1"))
    assert proc.returncode == 0, proc.stderr
    return results / "clean"


def pytest_configure(config):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
