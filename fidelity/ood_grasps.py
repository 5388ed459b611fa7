"""The OOD targets grasped in SIMPLER's engine and here: the same policy closed loop, and SIMPLER's actions replayed.

The pear, mustard bottle and tomato soup can were compared with SIMPLER's engine only for where they settle. Here the
policy family of ``fidelity.policy_family`` grasps each of them, alone at 5 of the single suite's 9 positions and
among distractors in 5 of its 36 distractor episodes, in SIMPLER's own env (``fidelity/simpler/ood_grasps.py``: every
object loaded through SIMPLER's custom-object path from ood-bench's prepared collision hulls, visual mesh and
density, with SIMPLER's material, damping, drop and settle; distractors as SIMPLER's ``distractor_model_ids``) and
here. Two comparisons follow from each suite's recording (``tests/data/simpler_ood_grasps.json``,
``tests/data/simpler_ood_distractor_grasps.json``), after where each object came to rest:

- **open loop**: SIMPLER's actions replayed here step by step; per episode the success label, whether the object is
  held at the end, and how far our object and TCP are from SIMPLER's at each step;
- **closed loop**: the same policy run here; its success label against SIMPLER's, per (policy, target) rate.

    python -m fidelity.ood_grasps [--suite single|distractor] [--json] [--open-loop-only]   # compare
    python -m fidelity.ood_grasps record --simpler-python PYTHON [--suite ...]             # re-record SIMPLER's side
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from fidelity import agreement
from fidelity.policy_family import GraspPolicy, run_episode

ROOT = Path(__file__).resolve().parent.parent
REFERENCES = {"single": ROOT / "tests" / "data" / "simpler_ood_grasps.json",
              "distractor": ROOT / "tests" / "data" / "simpler_ood_distractor_grasps.json"}
REFERENCE = REFERENCES["single"]
TARGETS = ("pear", "mustard_bottle", "tomato_soup_can")
POLICIES = ("exact", "across_1.5cm", "high_2cm")
POSITIONS = (0, 2, 4, 6, 8)  # of the single suite's 3x3 grid: its corners and centre
# of each target's 36 distractor episodes (4 textures x 9 positions, every episode its own distractors and drop
# poses): a corner and the centre of the first texture's, the centre of the next two and the far corner of the last
DISTRACTOR_EPISODES = (0, 4, 13, 22, 35)
HELD_STEPS = 80


def single_positions(target: str) -> list[tuple[tuple[float, float], tuple]]:
    """The single suite's distinct (xy, quat) placements of ``target``, in suite order."""
    from ood_bench.benchmark.suites import episodes

    seen = {}
    for e in episodes("single"):
        if e.target == target:
            seen.setdefault((e.spec.target.xy, e.spec.target.quat), None)
    return list(seen)


def distractor_episodes(target: str) -> list:
    """The distractor suite's episodes of ``target`` that are compared (``DISTRACTOR_EPISODES``)."""
    from ood_bench.benchmark.suites import episodes

    mine = [e for e in episodes("distractor") if e.target == target]
    return [mine[k] for k in DISTRACTOR_EPISODES]


def requests(targets=TARGETS, policies=POLICIES, positions=POSITIONS, suite: str = "single") -> list[dict]:
    if suite == "distractor":
        return [dict(target=t, xy=list(e.spec.target.xy), quat=list(e.spec.target.quat), policy=p, episode_id=e.id,
                     distractors=[dict(id=d.object_id, xy=list(d.xy), quat=list(d.quat)) for d in e.spec.distractors])
                for t in targets for p in policies for e in distractor_episodes(t)]
    return [dict(target=t, xy=list(xy), quat=list(q), policy=p)
            for t in targets for p in policies for k, (xy, q) in enumerate(single_positions(t)) if k in positions]


def object_ids(request_list: list[dict]) -> list[str]:
    """Every object the requests drop: their targets and distractors, each once."""
    ids = {}
    for r in request_list:
        ids.setdefault(r["target"], None)
        for d in r.get("distractors") or []:
            ids.setdefault(d["id"], None)
    return list(ids)


def merge_hulls(files: list[Path]) -> str:
    """One OBJ with each hull as its own object: SAPIEN 2's ``add_multiple_collisions_from_file`` makes one convex
    shape per mesh of the file, as SAPIEN 3 makes one per hull file here."""
    out, offset = [], 0
    for k, path in enumerate(files):
        lines = path.read_text().splitlines()
        vertices = [line for line in lines if line.startswith("v ")]
        out.append(f"o hull_{k}")
        out += vertices
        for line in lines:
            if line.startswith("f "):
                out.append("f " + " ".join(str(int(v.split("/")[0]) + offset) for v in line.split()[1:]))
        offset += len(vertices)
    return "\n".join(out) + "\n"


def write_simpler_assets(folder: Path, targets=TARGETS) -> Path:
    """SIMPLER's custom-object layout of our prepared targets: ``models/<id>/collision.obj`` (our hulls),
    ``textured.obj`` (our visual mesh and texture) and a model database with each one's density and box."""
    from ood_bench.benchmark import assets, catalogue

    database = {}
    for target in targets:
        files = assets.object_files(catalogue.get(target))
        model = folder / "models" / target
        model.mkdir(parents=True, exist_ok=True)
        (model / "collision.obj").write_text(merge_hulls(list(files["collisions"])))
        visual = Path(files["visual"])
        for sibling in visual.parent.iterdir():
            if sibling.suffix in (".mtl", ".png", ".jpg"):
                shutil.copy(sibling, model / sibling.name)
        shutil.copy(visual, model / "textured.obj")
        half = np.asarray(files["half_extents"], dtype=float)
        database[target] = dict(bbox=dict(min=(-half).tolist(), max=half.tolist()), scales=[files["scale"]],
                                density=files["density"])
    path = folder / "info_ood_bench_targets.json"
    path.write_text(json.dumps(database, indent=1))
    return path


def record(simpler_python: str, out: Path | None = None, suite: str = "single") -> Path:
    out = out or REFERENCES[suite]
    asked = requests(suite=suite)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        model_json = write_simpler_assets(folder, object_ids(asked))
        request = folder / "request.json"
        request.write_text(json.dumps(dict(asset_root=str(folder), model_json=str(model_json), episodes=asked)))
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        subprocess.run([simpler_python, "-m", "fidelity.simpler.ood_grasps", str(request), str(folder / "out.json")],
                       check=True, cwd=ROOT, env=env)
        data = json.loads((folder / "out.json").read_text())
    data["note"] = ("SIMPLER's own env (ManiSkill2_real2sim ef7a4d4, SAPIEN 2.2.2, GraspSingleCustomInScene-v0), physics "
                    "only, table top 0.870, robot at (0.35, 0.20); ood-bench's prepared objects through SIMPLER's "
                    "custom-object path" + (", distractors as SIMPLER's distractor_model_ids dropped at the suite's "
                    "drop poses" if suite == "distractor" else "") + "; fidelity/policy_family.py closed loop, 80 "
                    f"steps; recorded by python -m fidelity.ood_grasps record --suite {suite}")
    Path(out).write_text(json.dumps(data, separators=(",", ":")) + "\n")
    return Path(out)


def episode_spec(reference: dict):
    """Our episode of a recorded one: the target and any distractors at their drop poses."""
    from ood_bench.benchmark.episode import EpisodeSpec, PlacedObject

    distractors = tuple(PlacedObject(d["id"], tuple(d["xy"]), tuple(d["quat"]))
                        for d in reference.get("distractors") or [])
    return EpisodeSpec(target=PlacedObject(reference["target"], tuple(reference["xy"]), tuple(reference["quat"])),
                       distractors=distractors)


def settled_offsets_mm(env, reference: dict) -> dict:
    """How far each object rests from where SIMPLER's came to rest (xy, mm), just after the reset: the target's from
    SIMPLER's first state, the distractors' from their recorded settled poses."""
    u = env.unwrapped
    out = {reference["target"]: 1000 * float(np.linalg.norm(
        np.asarray(u.target.pose.sp.p)[:2] - np.asarray(reference["steps"][0]["obj_p"])[:2]))}
    settled = reference.get("distractors_settled") or {}
    for placed, actor in zip(reference.get("distractors") or [], u.distractor_actors):  # both in the layout's order
        if placed["id"] in settled:
            out[placed["id"]] = 1000 * float(np.linalg.norm(
                np.asarray(actor.pose.sp.p)[:2] - np.asarray(settled[placed["id"]])[:2]))
    return out


def _info(info: dict) -> dict:
    def flag(v):
        return bool(v.item() if hasattr(v, "item") else v)

    stats = info["episode_stats"]
    return dict(success=flag(info["success"]), is_grasped=flag(info["is_grasped"]), grasped_ever=flag(stats["grasped"]),
                n_lift_significant=int(np.asarray(stats["n_lift_significant"]).item()))


def replay(env, reference: dict) -> dict:
    """SIMPLER's actions of one episode, open loop here: labels and per-step distances to SIMPLER's state."""
    from fidelity.closed_loop import read_state

    env.reset(options={"episode": episode_spec(reference)})
    settled = settled_offsets_mm(env, reference)
    obj_mm, tcp_mm, info = [], [], {}
    for action, theirs in zip(reference["actions"], reference["steps"][1:]):
        _, _, _, _, raw = env.step(np.asarray(action, dtype=np.float64))
        info, state = _info(raw), read_state(env)
        obj_mm.append(1000 * float(np.linalg.norm(state["obj_p"] - np.asarray(theirs["obj_p"]))))
        tcp_mm.append(1000 * float(np.linalg.norm(state["tcp_p"] - np.asarray(theirs["tcp_p"]))))
    grasped = [s["is_grasped"] for s in reference["steps"][1:]]
    held = [d for d, g in zip(obj_mm, grasped) if g]
    return dict(success=info["success"], held_at_end=info["is_grasped"], max_obj_mm=max(obj_mm),
                max_obj_held_mm=max(held) if held else 0.0, max_tcp_mm=max(tcp_mm), obj_mm_at_end=obj_mm[-1],
                settled_mm=settled)


def closed_loop(env, reference: dict) -> dict:
    """The same policy closed loop here."""
    from fidelity.closed_loop import read_state

    def reset():
        env.reset(options={"episode": episode_spec(reference)})
        return read_state(env)

    def step(action):
        _, _, _, _, raw = env.step(np.asarray(action, dtype=np.float64))
        return read_state(env), _info(raw)

    return run_episode(GraspPolicy(reference["policy"]), reset, step, stop_when_decided=False)


def compare(references: list[dict], closed: bool = True) -> list[dict]:
    from ood_bench.sim.env import PickEnv

    env, rows = PickEnv(obs_mode="none"), []
    try:
        for ref in references:
            row = dict(target=ref["target"], policy=ref["policy"], xy=ref["xy"], episode_id=ref.get("episode_id"),
                       simpler_success=ref["success"],
                       simpler_held_at_end=ref["held_at_end"], replay=replay(env, ref))
            if closed:
                row["closed_loop"] = closed_loop(env, ref)
            rows.append(row)
    finally:
        env.close()
    return rows


def summary(rows: list[dict]) -> dict:
    """Label agreement open and closed loop, holds lost, the largest distances; per (target, policy) rates."""
    open_same = sum(r["replay"]["success"] == r["simpler_success"] for r in rows)
    dropped = sum(r["simpler_held_at_end"] and not r["replay"]["held_at_end"] for r in rows)
    rates = {}
    for r in rows:
        rate = rates.setdefault(f"{r['target']}/{r['policy']}", dict(simpler=0, replay=0, closed_loop=0, n=0))
        rate["n"] += 1
        rate["simpler"] += r["simpler_success"]
        rate["replay"] += r["replay"]["success"]
        rate["closed_loop"] += r.get("closed_loop", {}).get("success", False)
    settled = [(k == r["target"], mm) for r in rows for k, mm in r["replay"]["settled_mm"].items()]
    out = dict(episodes=len(rows), replay_same_label=open_same, replay_dropped_where_simpler_holds=dropped,
               max_obj_held_mm=max(r["replay"]["max_obj_held_mm"] for r in rows), rates=rates,
               max_target_settled_mm=max(mm for is_target, mm in settled if is_target),
               max_distractor_settled_mm=max((mm for is_target, mm in settled if not is_target), default=None))
    out["replay_agreement"] = rate_agreement(rates, "replay")
    if all("closed_loop" in r for r in rows):
        out["closed_loop_same_label"] = sum(r["closed_loop"]["success"] == r["simpler_success"] for r in rows)
        out["closed_loop_agreement"] = rate_agreement(rates, "closed_loop")
    return out


def rate_agreement(rates: dict, side: str) -> dict:
    """SIMPLER's two figures over the (target, policy) rates, SIMPLER's env the reference (``fidelity.agreement``)."""
    ours = [r[side] / r["n"] for r in rates.values()]
    reference = [r["simpler"] / r["n"] for r in rates.values()]
    return dict(pearson=round(agreement.pearson(ours, reference), 3), mmrv=round(agreement.mmrv(ours, reference), 3))


def print_table(rows: list[dict]) -> None:
    s = summary(rows)
    print(f"{'target / policy':<30} {'SIMPLER':>8} {'replayed':>9} {'closed loop':>12}")
    for key, r in s["rates"].items():
        print(f"{key:<30} {r['simpler']:>5}/{r['n']:<2} {r['replay']:>6}/{r['n']:<2} {r['closed_loop']:>9}/{r['n']:<2}")
    for r in rows:
        rep, closed = r["replay"], r.get("closed_loop", {})
        if (rep["success"] != r["simpler_success"] or rep["max_obj_held_mm"] > 10
                or closed.get("success", r["simpler_success"]) != r["simpler_success"]):
            at = r.get("episode_id") or f"{r['target']} at {r['xy']}"
            print(f"  {at} / {r['policy']}: SIMPLER {r['simpler_success']} (held at end "
                  f"{r['simpler_held_at_end']}), replayed {rep['success']} (held {rep['held_at_end']}, object "
                  f"{rep['max_obj_held_mm']:.1f} mm off while grasped), closed loop {closed.get('success', '-')}")
    where = f"targets rest within {s['max_target_settled_mm']:.1f} mm of SIMPLER's"
    if s["max_distractor_settled_mm"] is not None:
        where += f", distractors within {s['max_distractor_settled_mm']:.1f} mm"
    print(where)
    print(f"open loop: {s['replay_same_label']}/{s['episodes']} same label, "
          f"{s['replay_dropped_where_simpler_holds']} dropped where SIMPLER holds, object within "
          f"{s['max_obj_held_mm']:.1f} mm of SIMPLER's while grasped")
    print(f"open loop: rates r {s['replay_agreement']['pearson']}, MMRV {s['replay_agreement']['mmrv']}")
    if "closed_loop_same_label" in s:
        print(f"closed loop: {s['closed_loop_same_label']}/{s['episodes']} same label, rates r "
              f"{s['closed_loop_agreement']['pearson']}, MMRV {s['closed_loop_agreement']['mmrv']}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command")
    rec = sub.add_parser("record", help="run the family on the targets in SIMPLER's env and keep the recording")
    rec.add_argument("--simpler-python", required=True)
    rec.add_argument("--suite", choices=list(REFERENCES), default="single")
    rec.add_argument("--out", type=Path, default=None, help="default: the suite's file in tests/data")
    parser.add_argument("--suite", choices=list(REFERENCES), default="single")
    parser.add_argument("--reference", type=Path, default=None, help="default: the suite's file in tests/data")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--open-loop-only", action="store_true", help="skip the closed-loop reruns")
    args = parser.parse_args(argv)
    if args.command == "record":
        print(record(args.simpler_python, args.out, args.suite))
        return 0
    try:
        references = json.loads(Path(args.reference or REFERENCES[args.suite]).read_text())["episodes"]
    except (OSError, KeyError, ValueError) as error:
        print(f"fidelity.ood_grasps: cannot read the recording: {error}", file=sys.stderr)
        return 2
    rows = compare(references, closed=not args.open_loop_only)
    if args.json:
        print(json.dumps(dict(summary=summary(rows), episodes=rows)))
    else:
        print_table(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
