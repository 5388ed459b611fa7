"""The policy family's grasps on ood-bench's YCB targets in SIMPLER's own env; run in an environment with SIMPLER's env.

Drives a user's own install of SimplerEnv's ManiSkill2_real2sim (SAPIEN 2.2.2; ``MS2_REAL2SIM_ASSET_DIR`` set) and
imports only numpy code of this repository (``fidelity/policy_family.py``, the state adapter of
``fidelity/simpler/closed_loop.py``). The targets are loaded through SIMPLER's own custom-object path
(``GraspSingleCustomInScene-v0`` with ``asset_root``/``model_json``): ``python -m fidelity.ood_grasps record``
writes an asset folder holding ood-bench's prepared collision hulls and visual mesh for each target with its
density, so SIMPLER's env builds, drops, settles, grasps and evaluates the same object with SIMPLER's material and
damping. Each episode runs one family policy closed loop and keeps its actions and per-step state, so the same
actions can be replayed here open loop and the same policy rerun here closed loop.

    MS2_REAL2SIM_ASSET_DIR=... PYTHONPATH=. SIMPLER_PYTHON -m fidelity.simpler.ood_grasps REQUEST.json OUT.json

``REQUEST.json``: ``{"asset_root": DIR, "model_json": FILE, "episodes": [{"target", "xy", "quat", "policy"}]}``; an
episode of the distractor suite also has ``"distractors": [{"id", "xy", "quat"}]`` (drop poses), passed as SIMPLER's
``distractor_model_ids`` / ``distractor_obj_init_options``, so SIMPLER's env drops and settles them its own way (the
target first, then each distractor in turn). Each episode's output also holds the settled poses of its distractors.
"""

from __future__ import annotations

import sys

import numpy as np

from fidelity.policy_family import GraspPolicy
from fidelity.simpler import batch
from fidelity.simpler.closed_loop import CONTROL_MODE, ROBOT_INIT, lower_table_to_0870, read_state


def make_env(target: str, asset_root: str, model_json: str, distractors: bool = False):
    import gymnasium as gym
    import mani_skill2_real2sim.envs  # noqa: F401 - registers SIMPLER's envs

    extra = dict(distractor_model_ids=[]) if distractors else {}  # not None: reset then takes them from its options
    env = gym.make("GraspSingleCustomInScene-v0", obs_mode="state_dict", control_mode=CONTROL_MODE,
                   robot="google_robot_static", scene_name="dummy_tabletop", sim_freq=513, control_freq=3,
                   max_episode_steps=10**6, asset_root=asset_root, model_json=model_json, model_ids=[target], **extra)
    lower_table_to_0870(env)
    keep_table_at_0870(env)
    return env


def keep_table_at_0870(env) -> None:
    """A reset that names distractors rebuilds SIMPLER's scene, its table back at 0.882: lower every rebuilt arena
    before the objects are dropped on it (``_load_actors`` builds the arena first)."""
    u = env.unwrapped
    build_arena = u._load_arena_helper

    def build_lowered_arena(*args, **kwargs):
        build_arena(*args, **kwargs)
        lower_table_to_0870(env)

    u._load_arena_helper = build_lowered_arena


def _row(state: dict, info: dict | None = None) -> dict:
    row = {k: np.asarray(state[k], dtype=np.float64).round(7).tolist() for k in ("tcp_p", "tcp_q", "obj_p", "obj_q")}
    row["fingers"] = [round(float(f), 7) for f in state["fingers"]]
    if info is not None:
        row.update(is_grasped=bool(info["is_grasped"]), success=bool(info["success"]))
    return row


def episode(env, request: dict) -> dict:
    """One closed-loop episode of the request's policy; its actions, per-step state and SIMPLER's outcome."""
    options = {"obj_init_options": {"init_xy": list(request["xy"]), "init_rot_quat": list(request["quat"])},
               "robot_init_options": ROBOT_INIT}
    distractors = request.get("distractors") or []
    if distractors:
        options["distractor_model_ids"] = [d["id"] for d in distractors]
        options["distractor_obj_init_options"] = {
            d["id"]: {"init_xy": list(d["xy"]), "init_rot_quat": list(d["quat"])} for d in distractors}
    env.reset(options=options)
    settled = {a.name: np.concatenate([a.pose.p, a.pose.q]).astype(np.float64).round(7).tolist()
               for a in env.unwrapped.distractor_objs}
    policy, state = GraspPolicy(request["policy"]), read_state(env)
    actions, rows, info = [], [_row(state)], {}
    for _ in range(80):
        action = policy.act(state)
        _, _, _, _, info = env.step(np.asarray(action, dtype=np.float64))
        state = read_state(env)
        actions.append(np.asarray(action, dtype=np.float64).round(7).tolist())
        rows.append(_row(state, info))
    stats = info["episode_stats"]
    return dict(request, actions=actions, steps=rows, success=bool(info["success"]), grasped=bool(stats["grasped"]),
                consec_grasp=bool(stats["consec_grasp"]), n_lift_significant=int(stats["n_lift_significant"]),
                held_at_end=bool(info["is_grasped"]), **({"distractors_settled": settled} if distractors else {}))


def main(argv=None) -> int:
    def describe(item, output):
        name = item.get("episode_id", item["target"])
        return f"{name:<28} {item['policy']:<14} {item['xy']} success={output['success']}"

    return batch.run(sys.argv[1:] if argv is None else argv, __doc__,
                     key_of=lambda item: (item["target"], bool(item.get("distractors"))),
                     make_env=lambda item, request: make_env(item["target"], request["asset_root"],
                                                             request["model_json"],
                                                             distractors=bool(item.get("distractors"))),
                     episode=episode, describe=describe)


if __name__ == "__main__":
    sys.exit(main())
