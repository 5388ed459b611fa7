"""Make the tiny models (tests/policies/tiny_openvla, policy_testkit) and this folder's helpers importable."""

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
for folder in (HERE.parent / "policies", HERE):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def probe_data(tmp_path_factory):
    """A probe dataset rendered from the benchmark's scenes (the simulator: .venv only)."""
    pytest.importorskip("mani_skill")
    from revlakit import PROBE_SETTINGS

    from ood_bench.revla.probe.render import RenderSettings, render_dataset

    folder = tmp_path_factory.mktemp("probe_data")
    summary = render_dataset(folder, RenderSettings.create(**PROBE_SETTINGS), progress=False)
    assert summary["samples"] == 5 * 2 * 2
    return folder
