"""Our controller replays SIMPLER's own env responses (tests/data/controller_probes.json, recorded
there)."""

import json
from pathlib import Path

import numpy as np
import pytest

from ood_bench.benchmark.episode import coke_can_episode

pytestmark = pytest.mark.slow
PROBES = json.loads((Path(__file__).resolve().parent / "data" / "controller_probes.json").read_text())["probes"]


def actions_of(probe):
    if isinstance(probe["action_per_step"], str):  # "3x +1 then 3x -1"
        return [[0, 0, 0, 0, 0, 0, 1.0]] * 3 + [[0, 0, 0, 0, 0, 0, -1.0]] * 3
    return [probe["action_per_step"]] * len(probe["dp_mm"])


def rotation_angle(q_wxyz) -> float:
    return 2 * np.arccos(min(1.0, abs(float(q_wxyz[0]))))


@pytest.fixture(scope="module")
def replays(env):
    out = {}
    for name, probe in PROBES.items():
        env.reset(options={"episode": coke_can_episode("horizontal", (-0.235, 0.2))})
        start = env.agent.tcp_pose_at_base()
        steps = []
        for action in actions_of(probe):
            env.step(np.array(action, dtype=float))
            tcp = env.agent.tcp_pose_at_base()
            steps.append(((tcp.p - start.p) * 1000, rotation_angle((tcp * start.inv()).q), env.agent.finger_qpos()))
        out[name] = steps
    return out


@pytest.mark.parametrize("name", list(PROBES))
def test_probe_matches_simpler_each_step(replays, name):
    probe = PROBES[name]
    for step, (dp_mm, angle, fingers) in enumerate(replays[name]):
        np.testing.assert_allclose(dp_mm, probe["dp_mm"][step], atol=3.0, err_msg=f"{name} step {step + 1} TCP mm")
        assert angle == pytest.approx(probe["rot_angle_rad"][step], abs=0.01), f"{name} step {step + 1} rotation"
        np.testing.assert_allclose(fingers, probe["fingers_rad"][step], atol=0.03, err_msg=f"{name} step {step + 1} fingers")


def test_one_step_controller_would_fail_the_probe(replays):
    """The +5 cm probe is not reached in one step (6.1 mm): a naive controller is caught by the test above."""
    first_dx = replays["dx+0.05"][0][0][0]
    assert first_dx < 10.0 and abs(50.0 - first_dx) > 3.0
