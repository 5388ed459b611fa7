"""Closed-loop agreement with SIMPLER's env: the policy family's rates here against those recorded there.

Each policy of ``fidelity/policy_family.py`` runs closed loop on SIMPLER's 5x5 coke-can grid in the three
orientations (80 steps; the episode is SIMPLER's: ``coke_can_episode(orientation, xy)``, robot texture none,
physics only), reading the same state each step as on SIMPLER's side. The reference,
``tests/data/simpler_closed_loop.json``, holds the same policies' outcomes in SIMPLER's own env
(ManiSkill2_real2sim on SAPIEN 2.2.2), recorded by ``fidelity/simpler/closed_loop.py``. Printed per
(policy, orientation): SIMPLER's and our success counts, the difference and the episodes with the same label;
then Pearson r and MMRV over those rates with SIMPLER's env as the reference (``fidelity/agreement.py``) and the
rows more than 2 of 25 apart (issue 22's acceptance).

    .venv/bin/python -m fidelity.closed_loop [--policies NAME ...] [--orientations ...] [--limit N] [--every K]
                                             [--reference FILE] [--save FILE | --ours FILE] [--json]
                                             [--finger-torsion] [--slide-friction]

``--limit N`` runs the first N grid positions of each (policy, orientation) only (the figures are then over
those episodes). The full run is 75 episodes per policy (about 5-15 s each on one core); ``--save FILE`` keeps our
outcomes as they come and ``--ours FILE`` compares them later without running again.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from fidelity import agreement, emulations
from fidelity.policy_family import BY_NAME, FAMILY, GraspPolicy, run_episode

REFERENCE = Path(__file__).resolve().parent.parent / "tests" / "data" / "simpler_closed_loop.json"
ORIENTATIONS = ("horizontal", "vertical", "standing")
GRID_X = np.linspace(-0.35, -0.12, 5)  # SIMPLER's visual-matching coke-can grid
GRID_Y = np.linspace(-0.02, 0.42, 5)


def load_reference(path: Path | str | None = None) -> dict:
    return json.loads(Path(path or REFERENCE).read_text())


def read_state(env) -> dict:
    """The policy family's state (``policy_family.STATE_KEYS``) from our env (the poses ``privileged_state`` reports,
    read directly: its footprints are not needed here)."""
    u = env.unwrapped
    base, tcp, obj = u.agent.base_pose(), u.agent.tcp_pose_at_base(), u.target.pose.sp
    return dict(tcp_p=np.asarray(tcp.p, dtype=np.float64), tcp_q=np.asarray(tcp.q, dtype=np.float64),
                obj_p=np.asarray(obj.p, dtype=np.float64), obj_q=np.asarray(obj.q, dtype=np.float64),
                base_p=np.asarray(base.p, dtype=np.float64), base_q=np.asarray(base.q, dtype=np.float64),
                fingers=u.agent.finger_qpos())


def _flag(value) -> bool:
    return bool(value.item() if hasattr(value, "item") else value)


def _count(value) -> int:
    return int(value.item() if hasattr(value, "item") else value)


def episode(env, policy: GraspPolicy, orientation: str, xy) -> dict:
    from ood_bench.benchmark.episode import coke_can_episode

    def reset():
        env.reset(options={"episode": coke_can_episode(orientation, tuple(xy))})
        return read_state(env)

    def step(action):
        _, _, _, _, info = env.step(np.asarray(action, dtype=np.float64))
        return read_state(env), dict(success=_flag(info["success"]), is_grasped=_flag(info["is_grasped"]),
                                     grasped_ever=_flag(info["episode_stats"]["grasped"]),
                                     n_lift_significant=_count(info["episode_stats"]["n_lift_significant"]))

    return run_episode(policy, reset, step)


def grid_episodes(policies=None, orientations=None) -> list[dict]:
    """Every (policy, orientation, xy) of the full comparison, in SIMPLER's recording order (policy outer, then
    orientation, then SIMPLER's 5x5 grid, x outer)."""
    grid = [(float(x), float(y)) for x in GRID_X for y in GRID_Y]
    return [dict(policy=p.name, orientation=o, xy=list(xy)) for p in FAMILY if not policies or p.name in policies
            for o in ORIENTATIONS if not orientations or o in orientations for xy in grid]


def run_here(reference_episodes: list[dict], env=None, save: Path | None = None) -> list[dict]:
    """Our outcome of every episode in ``reference_episodes`` (same policy, orientation, xy); with ``save``, the
    outcomes so far are written there after every episode."""
    own = env is None
    if own:
        from ood_bench.sim.env import PickEnv

        env = PickEnv(obs_mode="none")
    out = []
    try:
        for r in reference_episodes:
            out.append(dict(policy=r["policy"], orientation=r["orientation"], xy=list(r["xy"]),
                            **episode(env, GraspPolicy(r["policy"]), r["orientation"], r["xy"])))
            if save:
                Path(save).write_text(json.dumps(dict(episodes=out)) + "\n")
        return out
    finally:
        if own:
            env.close()


def select(episodes: list[dict], policies=None, orientations=None, limit: int | None = None,
           every: int = 1) -> list[dict]:
    """The reference episodes of these policies / orientations: every ``every``-th grid position of each (0, every,
    2 every, ...), the first ``limit`` of those."""
    out, seen = [], {}
    for e in episodes:
        if (policies and e["policy"] not in policies) or (orientations and e["orientation"] not in orientations):
            continue
        key = (e["policy"], e["orientation"])
        index = seen[key] = seen.get(key, -1) + 1
        if index % every == 0 and (limit is None or index // every < limit):
            out.append(e)
    return out


def format_summary(s: dict) -> str:
    head = f"{'policy':<14} {'orientation':<11} {'SIMPLER':>7} {'ours':>5} {'diff':>5} {'same label':>10}"
    lines = [head, "-" * len(head)]
    for r in s["table"]:
        policy, orientation = r["setting"]
        mark = " *" if list(r["setting"]) in [list(o) for o in s["over_tolerance"]] else ""
        lines.append(f"{policy:<14} {orientation:<11} {r['reference']:>4}/{r['n']:<2} {r['ours']:>5} "
                     f"{r['difference']:>+5} {r['same_label']:>6}/{r['n']}{mark}")
    lines.append(f"\nPearson r {s['pearson_r']:.3f}, MMRV {s['mmrv']:.3f} (SIMPLER's env the reference), "
                 f"{s['same_label']} of {s['episodes']} episodes with the same label; "
                 f"* more than 2 apart: {len(s['over_tolerance'])} of {len(s['table'])} rows")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policies", nargs="*", choices=list(BY_NAME))
    parser.add_argument("--orientations", nargs="*", choices=ORIENTATIONS)
    parser.add_argument("--limit", type=int, default=None, help="the first N grid positions per (policy, orientation)")
    parser.add_argument("--every", type=int, default=1, help="every K-th grid position only (0, K, 2K, ...)")
    parser.add_argument("--reference", default=None,
                        help="SIMPLER's outcomes (default: tests/data/simpler_closed_loop.json)")
    parser.add_argument("--save", type=Path, default=None, help="write our outcomes to FILE as they come")
    parser.add_argument("--ours", type=Path, default=None, help="compare the outcomes --save wrote instead of running")
    parser.add_argument("--json", action="store_true", help="one JSON object: the summary and every episode")
    emulations.add_flags(parser)
    args = parser.parse_args(argv)
    emulations.apply(args)
    try:
        reference = select(load_reference(args.reference)["episodes"], args.policies, args.orientations, args.limit,
                           max(args.every, 1))
    except (OSError, ValueError, KeyError) as error:
        print(f"fidelity.closed_loop: cannot read SIMPLER's outcomes: {error}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    ours = json.loads(args.ours.read_text())["episodes"] if args.ours else run_here(reference, save=args.save)
    s = agreement.summary(agreement.pair_episodes(ours, reference))
    seconds = round(time.perf_counter() - started, 1)
    if args.json:
        print(json.dumps(dict(s, seconds=seconds, episodes_here=ours,
                              episodes_simpler=reference), indent=1, default=list))
    else:
        print(format_summary(s))
        print(f"\n{len(ours)} episodes here in {seconds:.0f} s")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
