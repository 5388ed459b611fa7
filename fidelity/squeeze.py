"""How hard the fingers squeeze, here and in SIMPLER's env, on the same actions.

SIMPLER's gripper controller plans every control step from the finger velocity SAPIEN 2 reports; for a finger
pressing an object that is PhysX 4.1's solver velocity, not the finger's motion, and the plan's start sets how far
the drive target runs ahead of the stalled finger, so how hard it squeezes. This port starts a pressing finger's
plan from the previous plan's end velocity (``GripperDeltaTargetPlannerController``), which is what SIMPLER's
fingers report on the coke can (clipped to the planner's 1 rad/s). ``tests/data/simpler_gripper_states.json`` holds
SIMPLER's gripper state after every step of the 48 reference coke-can replays and the 45 OOD single-suite grasps
(recorded by ``fidelity/simpler/gripper_states.py``); this module replays the same actions here and compares, per
object, over the steps where both envs grasp: the drive's lead (target - position), the object's normal impulse on
each finger per step, and the velocity SIMPLER's controller planned from.

``--simpler-velocity`` replays the OOD grasps with the pressing fingers' plans started from SIMPLER's recorded
velocities instead (a diagnostic: it needs SIMPLER's recording, so it is no emulation) and prints their labels.

    python -m fidelity.squeeze [--only coke|ood] [--json]
    python -m fidelity.squeeze --simpler-velocity [--json]
    python -m fidelity.squeeze record --simpler-python PYTHON      # SIMPLER's side again (docs: fidelity page)
    python -m fidelity.squeeze record --simpler-python PYTHON --solver-iterations 100 --out OTHER.json
    python -m fidelity.squeeze --reference OTHER.json [--solver-iterations 100]   # against it (this env at 100 too)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "tests" / "data" / "simpler_gripper_states.json"
SIDES = ("left", "right")


def requests() -> list[dict]:
    """Every reference coke-can replay (``<orientation>/<k>``) and OOD single-suite grasp
    (``<target>/<policy>/<k>``, with SIMPLER's closed-loop success label)."""
    from fidelity import ood_grasps, replay

    out = []
    for flag, episodes in replay.load_traces(None)["episodes"].items():
        orientation = replay.SIMPLER_ORIENTATIONS[flag]
        out += [dict(name=f"{orientation}/{k:02d}", orientation=orientation, xy=ep["xy"], actions=ep["actions"])
                for k, ep in enumerate(episodes)]
    for k, ep in enumerate(json.loads(ood_grasps.REFERENCE.read_text())["episodes"]):
        out.append(dict(name=f"{ep['target']}/{ep['policy']}/{k:02d}", target=ep["target"], xy=ep["xy"],
                        quat=ep["quat"], actions=ep["actions"], simpler_success=ep["success"]))
    return out


def group_of(name: str) -> str:
    return name.split("/")[0]


def record(simpler_python: str, out: Path | None = None, solver: dict | None = None) -> Path:
    """SIMPLER's side, into ``out``; ``solver`` (e.g. ``{"solver_iterations": 100}``) builds SIMPLER's scenes with
    other settings than its own (25 position and 1 velocity iteration)."""
    from fidelity import ood_grasps

    out = out or REFERENCE
    asked = requests()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        model_json = ood_grasps.write_simpler_assets(folder, sorted({r["target"] for r in asked if "target" in r}))
        request = folder / "request.json"
        request.write_text(json.dumps(dict(asset_root=str(folder), model_json=str(model_json), episodes=asked,
                                           solver=solver or {})))
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        harness = [simpler_python, "-m", "fidelity.simpler.gripper_states", str(request), str(folder / "out.json")]
        subprocess.run(harness, check=True, env=env, cwd=ROOT)
        data = json.loads((folder / "out.json").read_text())
    data["note"] = ("SIMPLER's env (ManiSkill2_real2sim, SAPIEN 2.2.2) replaying the actions of simpler_traces.json's "
                    "reference episodes and simpler_ood_grasps.json's episodes; after every control step, per finger "
                    "(left, right): joint position q, reported velocity v, drive target and velocity target, the "
                    "object's normal impulse on the finger's links over the step (N s), SIMPLER's is_grasped; "
                    "recorded by python -m fidelity.squeeze record")
    if solver:
        data["note"] += f"; SIMPLER's scene built with {solver} instead of its own solver settings"
        data["solver"] = solver
    Path(out).write_text(json.dumps(data, separators=(",", ":")) + "\n")
    return Path(out)


def load(path: Path | str | None = None) -> dict:
    """``{name: steps}`` of the recording."""
    return {ep["name"]: ep["steps"] for ep in json.loads(Path(path or REFERENCE).read_text())["episodes"]}


def _spec(request: dict):
    from fidelity.ood_grasps import episode_spec
    from ood_bench.benchmark.episode import coke_can_episode

    if "orientation" in request:
        return coke_can_episode(request["orientation"], tuple(request["xy"]))
    return episode_spec(dict(target=request["target"], xy=request["xy"], quat=request["quat"]))


def replay_here(env, request: dict, simpler_steps: list | None = None) -> dict:
    """The request's actions here; the same per-step gripper state as SIMPLER's recording, and the outcome. With
    ``simpler_steps``, a pressing finger's plan starts from the velocity SIMPLER reported after the step before."""
    from ood_bench.sim.handles import rigid_body

    u = env.unwrapped
    env.reset(options={"episode": _spec(request)})
    agent, target = u.agent, rigid_body(u.target)
    gripper = agent.controller.controllers["gripper"]
    order = [next(k for k, j in enumerate(gripper.joints) if j.name.endswith(f"finger_{side}")) for side in SIDES]
    impulse, step = np.zeros(2), [0]
    if simpler_steps is not None:
        def simpler_velocity():
            v = np.zeros(2)
            v[order] = simpler_steps[step[0] - 1]["v"] if step[0] > 0 else 0.0
            return v
        gripper.pressing_velocity = simpler_velocity

    step_hook = agent.before_simulation_step

    def read_contacts():  # the previous substep's contacts, before each substep
        for contact in agent.scene.px.get_contacts():
            bodies = contact.bodies
            if target not in bodies:
                continue
            name = (bodies[1] if bodies[0] is target else bodies[0]).entity.name
            for k, side in enumerate(SIDES):
                if "link_finger" in name and name.endswith(side):
                    impulse[k] += sum(float(np.linalg.norm(p.impulse)) for p in contact.points)
        return step_hook()

    agent.before_simulation_step = read_contacts
    steps, info = [], {}
    try:
        for action in request["actions"]:
            impulse[:] = 0.0
            _, _, _, _, info = env.step(np.asarray(action, dtype=np.float64))
            q, targets = gripper.sensed_qpos, gripper.last_drive_targets
            steps.append(dict(q=[float(q[k]) for k in order], target=[float(targets[k]) for k in order],
                              impulse=impulse.tolist(), grasped=_flag(info["is_grasped"])))
            step[0] += 1
    finally:
        agent.before_simulation_step = step_hook
        gripper.pressing_velocity = None
    return dict(steps=steps, success=_flag(info["success"]), held_at_end=_flag(info["is_grasped"]))


def _flag(value) -> bool:
    return bool(value.item() if hasattr(value, "item") else value)


def squeeze_by_object(recorded: dict, ours: dict) -> list[dict]:
    """Per object, over the steps both envs grasp (each finger a sample): the mean drive lead and impulse in both, and
    the median velocity SIMPLER planned the next step from."""
    groups: dict = {}
    for name, theirs in recorded.items():
        if name not in ours:
            continue
        g = groups.setdefault(group_of(name), dict(lead=[], impulse=[], velocity=[]))
        for s, o in zip(theirs, ours[name]["steps"]):
            if not (s["grasped"] and o["grasped"]):
                continue
            for k in range(2):
                g["lead"].append((s["target"][k] - s["q"][k], o["target"][k] - o["q"][k]))
                g["impulse"].append((s["impulse"][k], o["impulse"][k]))
                g["velocity"].append(s["v"][k])
    rows = []
    for name, g in groups.items():
        if not g["lead"]:
            continue
        lead, impulse = np.asarray(g["lead"]), np.asarray(g["impulse"])
        rows.append(dict(object=name, samples=len(lead), simpler_lead=float(lead[:, 0].mean()),
                         lead=float(lead[:, 1].mean()), simpler_impulse=float(impulse[:, 0].mean()),
                         impulse=float(impulse[:, 1].mean()), simpler_velocity=float(np.median(g["velocity"]))))
    return rows


def held_as_recorded(recorded: dict, ours: dict) -> dict:
    """Per object: (replays whose object is held at the last step here exactly when it is in the recording, replays)."""
    out: dict = {}
    for name, replayed in ours.items():
        n_same, n = out.get(group_of(name), (0, 0))
        out[group_of(name)] = (n_same + (replayed["held_at_end"] == recorded[name][-1]["grasped"]), n + 1)
    return out


def print_squeeze(rows: list[dict]) -> None:
    print(f"{'object':<16} {'samples':>7} {'lead SIMPLER':>12} {'ours':>6} {'impulse SIMPLER':>15} {'ours':>6} "
          f"{'ratio':>6} {'SIMPLER v':>9}")
    for r in rows:
        print(f"{r['object']:<16} {r['samples']:>7} {r['simpler_lead']:>12.3f} {r['lead']:>6.3f} "
              f"{r['simpler_impulse']:>15.1f} {r['impulse']:>6.1f} {r['impulse'] / r['simpler_impulse']:>6.2f} "
              f"{r['simpler_velocity']:>9.2f}")
    print("over the steps both envs grasp, per finger: lead = drive target - finger position (rad); impulse = the "
          "object's normal impulse on the finger's links per control step (N s); SIMPLER v = median reported finger "
          "velocity SIMPLER's controller plans the next step from (rad/s, clipped to 1 there)")


def _parser():
    from ood_bench.cli.common import Parser  # a bad argument is one line, exit status 2

    parser = Parser(prog="fidelity.squeeze", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command")
    rec = sub.add_parser("record", help="replay the episodes in SIMPLER's env and keep its gripper states")
    rec.add_argument("--simpler-python", required=True)
    rec.add_argument("--out", type=Path, default=None, help=f"default: {REFERENCE.relative_to(ROOT)}")
    rec.add_argument("--solver-iterations", type=int, default=None, help="SIMPLER's position iterations (its own: 25)")
    rec.add_argument("--solver-velocity-iterations", type=int, default=None, help="its velocity iterations (own: 1)")
    parser.add_argument("--reference", type=Path, default=None, help=f"default: {REFERENCE.relative_to(ROOT)}")
    parser.add_argument("--only", choices=("coke", "ood"), default=None)
    parser.add_argument("--simpler-velocity", action="store_true",
                        help="replay the OOD grasps with SIMPLER's reported velocities for the pressing fingers' plans")
    parser.add_argument("--solver-iterations", type=int, default=None,
                        help="this env's position iterations for the replays (its own: 25)")
    parser.add_argument("--json", action="store_true")
    return parser


def _record(parser, args) -> int:
    solver = {name: value for name, value in (("solver_iterations", args.solver_iterations),
                                              ("solver_velocity_iterations", args.solver_velocity_iterations))
              if value is not None}
    if any(value < 1 for value in solver.values()):
        parser.error("solver iterations must be at least 1")
    if solver and (args.out is None or args.out.resolve() == REFERENCE):
        parser.error("--out of its own is needed with other solver settings (the shipped recording is SIMPLER's own)")
    print(record(args.simpler_python, args.out, solver))
    return 0


def _replay_all(asked: list[dict], recorded: dict, simpler_velocity: bool, solver_iterations: int | None) -> dict:
    from ood_bench.sim.env import PickEnv

    solver = {} if solver_iterations is None else dict(
        sim_config=dict(scene_config=dict(solver_position_iterations=solver_iterations)))
    env, ours = PickEnv(obs_mode="none", **solver), {}
    try:
        for request in asked:
            theirs = recorded[request["name"]] if simpler_velocity else None
            ours[request["name"]] = replay_here(env, request, theirs)
    finally:
        env.close()
    return ours


def main(argv=None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command == "record":
        return _record(parser, args)
    if args.solver_iterations is not None and args.solver_iterations < 1:
        parser.error("solver iterations must be at least 1")
    try:
        recorded = load(args.reference)
    except (OSError, KeyError, ValueError) as error:
        print(f"fidelity.squeeze: cannot read the recording: {error}", file=sys.stderr)
        return 2
    asked = [r for r in requests() if r["name"] in recorded]
    if args.simpler_velocity or args.only == "ood":
        asked = [r for r in asked if "target" in r]
    elif args.only == "coke":
        asked = [r for r in asked if "orientation" in r]
    ours = _replay_all(asked, recorded, args.simpler_velocity, args.solver_iterations)
    rows = squeeze_by_object(recorded, ours)
    labels = {r["name"]: dict(ours=ours[r["name"]]["success"], simpler=r["simpler_success"]) for r in asked
              if "simpler_success" in r}
    same = sum(v["ours"] == v["simpler"] for v in labels.values())
    held = held_as_recorded(recorded, ours)
    if args.json:
        print(json.dumps(dict(squeeze=rows, labels=labels, same_label=same, held_as_recorded=held)))
        return 0
    print_squeeze(rows)
    print("held at the end as in the recording: "
          + ", ".join(f"{group} {n_same}/{n}" for group, (n_same, n) in held.items()))
    if labels:
        print(f"OOD grasps: {same} of {len(labels)} success labels the same as SIMPLER's"
              + (" (plans from SIMPLER's reported finger velocities)" if args.simpler_velocity else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
