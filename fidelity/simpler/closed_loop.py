"""Run the policy family closed loop in SIMPLER's own env and write the outcomes (numbers only).

Runs in an environment with SimplerEnv's ManiSkill2_real2sim (SAPIEN 2.2.2) and its assets
(``MS2_REAL2SIM_ASSET_DIR``), not in ood-bench's; it imports only ``fidelity/policy_family.py`` (numpy) from this
repository. SAPIEN 2 needs a Vulkan device even to simulate; without a GPU see
``docs/fidelity.md`` (the lavapipe layer). From the repository root:

    MS2_REAL2SIM_ASSET_DIR=.../ManiSkill2_real2sim/data PYTHONPATH=. SIMPLER_PYTHON -m fidelity.simpler.closed_loop \
        [--policies exact along_1.5cm ...] [--orientations horizontal vertical standing] [--out FILE] \
        [--solver-iterations N --out OTHER_FILE]     # SIMPLER's scenes with N position iterations (its own: 25)

SIMPLER's settings are those of every reference recording (``tests/data/simpler_traces.json``): env
``GraspSingleOpenedCokeCanInScene-v0`` with the orientation flag (``lr_switch`` horizontal, ``laid_vertically``
vertical, ``upright`` standing), ``google_robot_static``, the planner control mode, sim 513 Hz / control 3 Hz,
scene ``dummy_tabletop`` (table top 0.870), robot at (0.35, 0.20) facing -x, physics only (``state_dict``).
The grid is SIMPLER's visual-matching 5x5 grid (x in linspace(-0.35, -0.12, 5) outer, y in
linspace(-0.02, 0.42, 5) inner), 80 steps; the outcome is the ``success`` of the last step, as SimplerEnv's
evaluation takes it. One env per orientation is reset per episode (``obj_init_options.init_xy``: SIMPLER's drop
and settle). Results are written after every (policy, orientation), so an interrupted run keeps what it has.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from fidelity.policy_family import BY_NAME, FAMILY, GraspPolicy, run_episode

CONTROL_MODE = "arm_pd_ee_delta_pose_align_interpolate_by_planner_gripper_pd_joint_target_delta_pos_interpolate_by_planner"
ORIENTATION_FLAGS = {"horizontal": "lr_switch", "vertical": "laid_vertically", "standing": "upright"}
ROBOT_INIT = {"init_xy": [0.35, 0.20], "init_rot_quat": [0, 0, 0, 1]}
GRID_X = np.linspace(-0.35, -0.12, 5)
GRID_Y = np.linspace(-0.02, 0.42, 5)
GRID = [(float(x), float(y)) for x in GRID_X for y in GRID_Y]  # SIMPLER's loop order: x outer, y inner
DEFAULT_OUT = Path(__file__).resolve().parents[2] / "tests" / "data" / "simpler_closed_loop.json"


def make_env(orientation: str):
    import gymnasium as gym
    import mani_skill2_real2sim.envs  # noqa: F401 - registers SIMPLER's envs

    env = gym.make("GraspSingleOpenedCokeCanInScene-v0", obs_mode="state_dict", control_mode=CONTROL_MODE,
                   robot="google_robot_static", scene_name="dummy_tabletop", sim_freq=513, control_freq=3,
                   max_episode_steps=10**6, **{ORIENTATION_FLAGS[orientation]: True})
    lower_table_to_0870(env)
    return env


def use_solver(settings: dict) -> None:
    """Build every SIMPLER scene of this process with ``settings`` (attributes of SAPIEN 2's ``SceneConfig``) over
    SIMPLER's own, through its envs' ``_get_default_scene_config`` hook (the one its subclasses override)."""
    from mani_skill2_real2sim.envs.sapien_env import BaseEnv

    # SIMPLER's own hook, also when called again (each env of a harness run asks for the same settings)
    simpler_config = getattr(BaseEnv._get_default_scene_config, "simpler_config", BaseEnv._get_default_scene_config)

    def scene_config(self):
        config = simpler_config(self)
        for name, value in settings.items():
            if not hasattr(config, name):
                raise ValueError(f"SAPIEN's SceneConfig has no {name!r}")
            setattr(config, name, value)
        return config

    scene_config.simpler_config = simpler_config
    BaseEnv._get_default_scene_config = scene_config


def lower_table_to_0870(env) -> None:
    """SIMPLER's ``dummy_tabletop`` box has its top at 0.882 (and its code ignores ``scene_offset`` for it); every
    reference recording has it at 0.870, the ``scene_table_height`` of the real coke-can scene. Moving the static
    arena down 12 mm once, before the first episode's reset, gives that table: replaying the recorded traces of
    ``tests/data/simpler_traces.json`` then follows them within 0.02 mm at the first step (12 mm off without it).
    Added by the integrator after the first recording ran on the 0.882 table; re-record with this in place."""
    import sapien.core as sapien

    arena = env.unwrapped.arena
    arena.set_pose(sapien.Pose(np.asarray(arena.pose.p) + np.array([0.0, 0.0, -0.012]), arena.pose.q))


def read_state(env) -> dict:
    """The policy family's state (``policy_family.STATE_KEYS``) from SIMPLER's env."""
    u = env.unwrapped
    base = u.agent.robot.pose
    tcp = base.inv() * u.tcp.pose
    names = [j.name for j in u.agent.robot.get_active_joints()]
    qpos = u.agent.robot.get_qpos()
    fingers = [float(qpos[names.index(n)]) for n in ("joint_finger_right", "joint_finger_left")]
    return dict(tcp_p=np.asarray(tcp.p), tcp_q=np.asarray(tcp.q), obj_p=np.asarray(u.obj.pose.p),
                obj_q=np.asarray(u.obj.pose.q), base_p=np.asarray(base.p), base_q=np.asarray(base.q), fingers=fingers)


def episode(env, policy: GraspPolicy, xy) -> dict:
    def reset():
        env.reset(options={"obj_init_options": {"init_xy": list(xy)}, "robot_init_options": ROBOT_INIT})
        return read_state(env)

    def step(action):
        _, _, _, _, info = env.step(np.asarray(action, dtype=np.float64))
        return read_state(env), dict(success=bool(info["success"]), is_grasped=bool(info["is_grasped"]),
                                     grasped_ever=bool(info["episode_stats"]["grasped"]),
                                     n_lift_significant=int(info["episode_stats"]["n_lift_significant"]))

    return run_episode(policy, reset, step)


def record(policies, orientations, out: Path, solver: dict | None = None) -> dict:
    data = json.loads(out.read_text()) if out.exists() else {}
    if data.get("episodes") and data.get("solver") != solver:  # one file, one setting
        raise ValueError(f"{out} was recorded with solver settings {data.get('solver')}, not {solver}")
    if solver:  # SIMPLER's scenes built with other settings (use_solver)
        data["solver"] = solver
    data.setdefault("note", "SIMPLER's own env (ManiSkill2_real2sim ef7a4d4, SAPIEN 2.2.2), physics only, "
                            "table top 0.870; fidelity/policy_family.py closed loop on SIMPLER's 5x5 coke-can grid, 80 steps; "
                            "recorded by fidelity/simpler/closed_loop.py")
    data.setdefault("family", {})
    episodes = data.setdefault("episodes", [])
    done = {(e["policy"], e["orientation"]) for e in episodes}
    envs = {}
    for name in policies:  # policy outer: an interrupted run keeps whole policies
        for orientation in orientations:
            if (name, orientation) in done:
                continue
            env = envs.get(orientation) or envs.setdefault(orientation, make_env(orientation))
            data["family"][name] = BY_NAME[name].as_dict()
            started = time.perf_counter()
            for xy in GRID:
                outcome = episode(env, GraspPolicy(name), xy)
                episodes.append(dict(policy=name, orientation=orientation, xy=list(xy), **outcome))
            rows = [e for e in episodes if e["policy"] == name and e["orientation"] == orientation]
            print(f"{name:<14} {orientation:<10} {sum(e['success'] for e in rows):>2}/25 "
                  f"({time.perf_counter() - started:.0f} s)", flush=True)
            out.write_text(json.dumps(data, indent=0, separators=(",", ":")) + "\n")
    for env in envs.values():
        env.close()
    return data


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policies", nargs="*", default=[p.name for p in FAMILY], choices=list(BY_NAME))
    parser.add_argument("--orientations", nargs="*", default=list(ORIENTATION_FLAGS), choices=list(ORIENTATION_FLAGS))
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON file; existing (policy, orientation) kept")
    parser.add_argument("--solver-iterations", type=int, default=None,
                        help="build SIMPLER's scenes with this many position iterations instead of its 25")
    args = parser.parse_args(argv)
    if args.solver_iterations is not None:
        if args.solver_iterations < 1 or args.out.resolve() == DEFAULT_OUT:
            print("fidelity.simpler.closed_loop: --solver-iterations needs a value >= 1 and an --out of its own "
                  "(the default file is SIMPLER's own settings)", file=sys.stderr)
            return 2
    solver = None if args.solver_iterations is None else {"solver_iterations": args.solver_iterations}
    if solver:
        use_solver(solver)
    try:
        record(args.policies, args.orientations, args.out, solver)
    except ValueError as error:
        print(f"fidelity.simpler.closed_loop: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
