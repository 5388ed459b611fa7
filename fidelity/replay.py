"""Replay action sequences recorded in SIMPLER's own env and measure how far ours departs from it.

The reference file (``tests/data/simpler_traces.json``, recorded in SIMPLER's own env: ManiSkill2_real2sim on
SAPIEN 2.2.2, physics only; the docs' fidelity page says how) holds scripted grasp episodes of the coke can in each of SIMPLER's three
orientations and short probes that close the gripper on nothing. Each has the actions and, after every
control step, SIMPLER's TCP pose (robot-base frame), finger qpos, object pose, ``is_grasped`` and
``success``. Replaying the actions open-loop here and comparing step by step is the fidelity measure of the
physics: the same actions must give the same outcome, or a policy's success rate here is not comparable with
the published ones. The validation file adds random action sequences and "holds": a grasp, a short lift and
20 steps of holding still, where the measure is how far the hand creeps while nothing is commanded.

Run from the repository root:

    .venv/bin/python -m fidelity.replay [--traces FILE | validation] [--orientation horizontal ...] [--limit N]
                                        [--no-probes] [--no-holds] [--json]

Per group (the closing-on-nothing probes and each coke-can orientation): SIMPLER's and our success counts,
how many episodes get the same success label, how many hold the can at the last step where SIMPLER's does,
and the worst per-step TCP position / rotation, finger and object (while SIMPLER's is grasped) errors; for the
holds also how far the hand creeps per step while nothing is commanded, ours and SIMPLER's. ``--json`` prints
one JSON object with the groups and every replay's errors.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ood_bench.benchmark.rotations import quat_angle
from fidelity import emulations

# SIMPLER's orientation flags -> our orientation names
SIMPLER_ORIENTATIONS = {"lr_switch": "horizontal", "laid_vertically": "vertical", "upright": "standing"}
# where the probes start unless they say otherwise (reference README: horizontal can at (-0.35, -0.02))
PROBE_XY = (-0.35, -0.02)
# SIMPLER's object counts as "still in the hand" at the last step when it is grasped there
HELD_KEY = "is_grasped"
# An arm joint this close to its limit (rad) is where a driven joint slows (the drive target is clamped to the
# limit) and the other joints take up the motion: from there an offset in the hand grows fastest (README "What is
# still different"), so the object error is also reported up to the first such step.
LIMIT_MARGIN = 0.03


@dataclass
class StepState:
    tcp_p: list
    tcp_q: list
    fingers: list
    obj_p: list
    obj_q: list
    is_grasped: bool
    success: bool
    arm_near_limit: bool = False


@dataclass
class Replay:
    """One reference sequence replayed here, with SIMPLER's rows beside ours."""

    name: str
    orientation: str
    xy: tuple
    ours: list[StepState]
    simpler: list[dict]
    simpler_success: bool
    our_success: bool
    hold_from: int | None = None  # holds: index of the first of the zero actions that end the sequence

    def creep(self) -> dict:
        """How far the TCP moves per step while nothing is commanded (mm per step; holds only): from the end of
        the first zero-action step (the lift's own motion has stopped by then) to the last step."""
        if self.hold_from is None or len(self.simpler) < self.hold_from + 2:
            return {}
        def per_step(rows):
            start, end = rows[self.hold_from], rows[-1]
            return 1000 * float(np.linalg.norm(np.subtract(end, start))) / (len(rows) - 1 - self.hold_from)
        return dict(creep_mm_per_step=per_step([s.tcp_p for s in self.ours]),
                    simpler_creep_mm_per_step=per_step([r["tcp_p"] for r in self.simpler]))

    def errors(self) -> dict:
        """Worst per-step differences: TCP position (mm), TCP rotation (rad), fingers (rad), object (mm)
        while SIMPLER's object is grasped (over all steps, and before an arm joint of ours first comes within
        ``LIMIT_MARGIN`` of its limit), and whether the object is in the hand at the end in both."""
        tcp_mm = tcp_rad = finger_rad = obj_mm_grasped = obj_mm_before_limit = 0.0
        reached_limit = False
        for ours, ref in zip(self.ours, self.simpler):
            reached_limit = reached_limit or ours.arm_near_limit
            tcp_mm = max(tcp_mm, 1000 * float(np.linalg.norm(np.subtract(ours.tcp_p, ref["tcp_p"]))))
            tcp_rad = max(tcp_rad, quat_angle(ours.tcp_q, ref["tcp_q"]))
            finger_rad = max(finger_rad, float(np.max(np.abs(np.subtract(ours.fingers, ref["fingers"])))))
            if ref["is_grasped"]:
                obj_mm = 1000 * float(np.linalg.norm(np.subtract(ours.obj_p, ref["obj_p"])))
                obj_mm_grasped = max(obj_mm_grasped, obj_mm)
                if not reached_limit:
                    obj_mm_before_limit = max(obj_mm_before_limit, obj_mm)
        return dict(tcp_mm=tcp_mm, tcp_rad=tcp_rad, finger_rad=finger_rad, obj_mm_while_grasped=obj_mm_grasped,
                    obj_mm_before_joint_limit=obj_mm_before_limit,
                    held_at_end_simpler=bool(self.simpler[-1][HELD_KEY]), held_at_end_ours=bool(self.ours[-1].is_grasped),
                    same_label=self.simpler_success == self.our_success, **self.creep())


TRACE_FILES = {
    "reference": "simpler_traces.json",  # the project's reference recordings of SIMPLER's env
    "validation": "simpler_traces_validation.json",  # recorded for ood-bench, see its "note"
}


def default_trace_file(name: str = "reference") -> Path:
    """A copy of SIMPLER's recordings kept with the tests (``tests/data``)."""
    return Path(__file__).resolve().parent.parent / "tests" / "data" / TRACE_FILES[name]


def load_traces(path: Path | str | None = None) -> dict:
    """Traces from ``path``, or by name ("reference", "validation") from ``tests/data``."""
    if path is None or str(path) in TRACE_FILES:
        path = default_trace_file(str(path or "reference"))
    return json.loads(Path(path).read_text())


def replay(env, actions, orientation: str, xy, name: str = "", reference: list[dict] | None = None,
           reference_success: bool | None = None) -> Replay:
    """Reset ``env`` to the coke can at ``xy`` in ``orientation`` (robot texture none) and replay ``actions``."""
    from ood_bench.benchmark.episode import coke_can_episode

    env.reset(options={"episode": coke_can_episode(orientation, tuple(xy))})
    ours = []
    info = {}
    for action in actions:
        _, _, _, _, info = env.step(np.asarray(action, dtype=np.float64))
        ours.append(observe(env, info))
    return Replay(name=name, orientation=orientation, xy=tuple(xy), ours=ours, simpler=reference or [],
                  simpler_success=bool(reference_success), our_success=bool(ours[-1].success) if ours else False)


def observe(env, info) -> StepState:
    state = env.unwrapped.privileged_state()
    tcp, obj = state["tcp_pose_at_base"], state["target_pose"]
    return StepState(tcp_p=tcp[:3].tolist(), tcp_q=tcp[3:].tolist(), fingers=state["finger_qpos"].tolist(),
                     obj_p=obj[:3].tolist(), obj_q=obj[3:].tolist(), is_grasped=bool(_item(info["is_grasped"])),
                     success=bool(_item(info["success"])), arm_near_limit=arm_near_limit(env))


def arm_near_limit(env, margin: float = LIMIT_MARGIN) -> bool:
    """Whether any arm joint is within ``margin`` (rad) of one of its limits."""
    agent = env.unwrapped.agent
    arm = agent.controller.controllers["arm"].active_joint_indices.cpu().numpy()
    qpos = agent.robot.get_qpos().cpu().numpy().reshape(-1)[arm]
    limits = agent.robot.get_qlimits().cpu().numpy().reshape(-1, 2)[arm]
    return bool(np.any(np.minimum(qpos - limits[:, 0], limits[:, 1] - qpos) < margin))


def _item(value):
    return value.item() if hasattr(value, "item") else value


def replay_episodes(env, traces: dict, orientations=None, limit: int | None = None) -> list[Replay]:
    out = []
    for flag, episodes in traces.get("episodes", {}).items():
        orientation = SIMPLER_ORIENTATIONS[flag]
        if orientations and orientation not in orientations:
            continue
        for k, ep in enumerate(episodes[:limit]):
            out.append(replay(env, ep["actions"], orientation, ep["xy"], name=f"{orientation}/{k:02d}",
                              reference=ep["steps"], reference_success=ep["success"]))
    return out


def replay_holds(env, traces: dict, orientations=None, limit: int | None = None) -> list[Replay]:
    """The grasp-lift-hold sequences of the validation file (``holds``), named ``hold/<orientation>/<k>``."""
    out, per_orientation = [], {}
    for name, hold in traces.get("holds", {}).items():
        orientation = SIMPLER_ORIENTATIONS[hold["orientation"]]
        per_orientation[orientation] = per_orientation.get(orientation, 0) + 1
        if (orientations and orientation not in orientations) or (limit and per_orientation[orientation] > limit):
            continue
        replay = replay_one(env, hold, orientation, name=f"hold/{orientation}/{name.rsplit('_', 1)[-1]}")
        replay.hold_from = int(hold["hold_from"])
        out.append(replay)
    return out


def replay_one(env, recorded: dict, orientation: str, name: str) -> Replay:
    return replay(env, recorded["actions"], orientation, recorded.get("xy", PROBE_XY), name=name,
                  reference=recorded["steps"], reference_success=recorded["steps"][-1]["success"])


def replay_probes(env, traces: dict) -> list[Replay]:
    """The short sequences; each starts from its own ``xy`` / ``orientation`` or the reference probes' start."""
    return [replay_one(env, p, SIMPLER_ORIENTATIONS[p.get("orientation", "lr_switch")], name=f"probe/{name}")
            for name, p in traces.get("probes", {}).items()]


ERROR_KEYS = ("tcp_mm", "tcp_rad", "finger_rad", "obj_mm_while_grasped", "obj_mm_before_joint_limit")
CREEP_KEYS = ("creep_mm_per_step", "simpler_creep_mm_per_step")


@dataclass
class Summary:
    group: str
    n: int
    simpler_successes: int
    our_successes: int
    same_label: int
    held_at_end_simpler: int
    held_at_end_both: int
    worst: dict = field(default_factory=dict)

    def as_dict(self):
        return asdict(self)


def summarise(replays: list[Replay], group_of=lambda r: r.orientation) -> list[Summary]:
    groups: dict[str, list[Replay]] = {}
    for r in replays:
        groups.setdefault(group_of(r), []).append(r)
    out = []
    for group, rs in groups.items():
        errs = [r.errors() for r in rs]
        worst = {k: max(e[k] for e in errs) for k in ERROR_KEYS + CREEP_KEYS if all(k in e for e in errs)}
        out.append(Summary(group=group, n=len(rs), simpler_successes=sum(r.simpler_success for r in rs),
                           our_successes=sum(r.our_success for r in rs), same_label=sum(e["same_label"] for e in errs),
                           held_at_end_simpler=sum(e["held_at_end_simpler"] for e in errs),
                           held_at_end_both=sum(e["held_at_end_simpler"] and e["held_at_end_ours"] for e in errs),
                           worst=worst))
    return out


def group_of(replay: Replay) -> str:
    """'probe' for the probes and random sequences, 'hold <orientation>' for the holds, else the orientation."""
    if replay.name.startswith("probe/"):
        return "probe"
    return f"hold {replay.orientation}" if replay.name.startswith("hold/") else replay.orientation


def format_summaries(summaries: list[Summary]) -> str:
    head = (f"{'group':<15} {'n':>3} {'SIMPLER':>7} {'ours':>5} {'same label':>10} {'held@80':>9} "
            f"{'TCP mm':>7} {'TCP rad':>8} {'fingers':>8} {'object mm':>9} {'<limit':>7}")
    lines = [head, "-" * len(head)]
    for s in summaries:
        w = s.worst
        lines.append(f"{s.group:<15} {s.n:>3} {s.simpler_successes:>7} {s.our_successes:>5} "
                     f"{s.same_label:>4}/{s.n:<5} {s.held_at_end_both:>3}/{s.held_at_end_simpler:<5} "
                     f"{w['tcp_mm']:>7.1f} {w['tcp_rad']:>8.4f} {w['finger_rad']:>8.3f} {w['obj_mm_while_grasped']:>9.1f} "
                     f"{w['obj_mm_before_joint_limit']:>7.1f}")
    for s in summaries:
        if "creep_mm_per_step" in s.worst:
            lines.append(f"{s.group}: the hand creeps while holding still up to {s.worst['creep_mm_per_step']:.3f} mm "
                         f"per step (SIMPLER: up to {s.worst['simpler_creep_mm_per_step']:.3f})")
    lines.append("held@80: ours still grasped at the last step / SIMPLER's still grasped; object: worst distance "
                 "while SIMPLER's is grasped (<limit: before an arm joint comes within "
                 f"{LIMIT_MARGIN} rad of its limit); fingers in rad")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--traces", default=None, help="recorded SIMPLER traces: a file, or reference (default) | validation from tests/data")
    parser.add_argument("--orientation", nargs="*", choices=sorted(SIMPLER_ORIENTATIONS.values()),
                        help="only these coke-can orientations")
    parser.add_argument("--limit", type=int, default=None, help="at most N episodes per orientation")
    parser.add_argument("--no-probes", action="store_true", help="skip the closing-on-nothing probes")
    parser.add_argument("--no-holds", action="store_true", help="skip the grasp-lift-hold sequences (validation set)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    emulations.add_flags(parser)
    args = parser.parse_args(argv)
    emulations.apply(args)
    if args.limit is not None and args.limit < 1:
        parser.error("--limit must be at least 1")
    try:
        traces = load_traces(args.traces)
    except (OSError, ValueError) as error:
        print(f"fidelity.replay: cannot read the traces: {error}", file=sys.stderr)
        return 2

    from ood_bench.sim.env import PickEnv

    started = time.perf_counter()
    env = PickEnv(obs_mode="state_dict")
    replays = [] if args.no_probes else replay_probes(env, traces)
    replays += replay_episodes(env, traces, orientations=args.orientation, limit=args.limit)
    if not args.no_holds:
        replays += replay_holds(env, traces, orientations=args.orientation, limit=args.limit)
    env.close()
    summaries = summarise(replays, group_of=group_of)
    if args.json:
        print(json.dumps({"groups": [s.as_dict() for s in summaries],
                          "replays": [{"name": r.name, "xy": r.xy, "simpler_success": r.simpler_success,
                                       "our_success": r.our_success, **r.errors()} for r in replays],
                          "seconds": round(time.perf_counter() - started, 1)}, indent=1))
        return 0
    print(format_summaries(summaries))
    print(f"\n{len(replays)} replays in {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
