"""Episode records as the runner writes them, for the tests of records and tables."""

from ood_bench.benchmark import suites

OOD_SUITES = {s.name for s in suites.definitions("II")}
ORIENTATIONS = [s.name for s in suites.definitions("I")]


def rec(policy, episode_id, success, grasped=None, consecutive=None, error="", run_id="run"):
    suite = episode_id.split("/")[0]
    target = episode_id.split("/")[1] if suite in OOD_SUITES else "coke_can"
    grasped = success if grasped is None else grasped
    return {
        "run_id": run_id, "policy": policy, "suite": suite, "episode_id": episode_id,
        "target": target, "orientation": suite if suite in ORIENTATIONS else "", "obj_x": -0.35,
        "obj_y": -0.02, "robot_texture": "none", "success": success, "grasped": grasped,
        "consecutive_grasp": success if consecutive is None else consecutive, "lifted": success,
        "n_lift_significant": 0, "steps": 80, "seconds": 1.0, "error": error,
    }
