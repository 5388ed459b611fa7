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
    from ood_bench.env import PickEnv

    e = PickEnv()
    yield e
    e.close()


def pytest_configure(config):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
