"""The settle procedure against SIMPLER: a YCB target comes to rest where it does in SIMPLER's own env."""

import json
from pathlib import Path

import numpy as np
import pytest

from ood_bench.benchmark import suites
from ood_bench.sim.handles import rigid_body

pytestmark = pytest.mark.slow
DROPS = json.loads((Path(__file__).resolve().parent / "data" / "simpler_drops.json").read_text())
# SIMPLER's own free phase moves the soup can 2.2 mm; a few mm is the settle's noise, the pear slid 31 mm
MAX_OFFSET_MM = 6.0


@pytest.mark.parametrize("object_id", sorted(DROPS["objects"]))
def test_target_rests_where_simplers_does(env, object_id):
    episode = suites.find_episode(f"single/{object_id}/000")
    assert list(episode.spec.target.xy) == DROPS["drop_xy"]
    env.reset(options={"episode": episode.spec})
    rest = env.settled_poses[env.target.name][:2].astype(np.float64)
    ours_mm = (rest - np.asarray(DROPS["drop_xy"])) * 1000
    simpler_mm = np.asarray(DROPS["objects"][object_id]["settled_minus_drop_mm"])
    offset = float(np.linalg.norm(ours_mm - simpler_mm))
    assert offset <= MAX_OFFSET_MM, f"{object_id} rests at {ours_mm.round(1)} mm from its drop point, SIMPLER's at {simpler_mm}"
    # the locked phase's stiffened inertia is gone once the body is free (scaled, it would be ~1e4 x this)
    assert max(rigid_body(env.target).inertia) < 1e-2
