"""Generate the distractor layouts of every suite with ``layouts`` in scenes/suites.yaml (the distractor
suite: scenes/distractor_layouts.json), one checked layout per episode.

    python scripts/generate_distractor_layouts.py [--seed 20240915] [--only distractor/pear/000]
    python scripts/generate_distractor_layouts.py --resettle   # after a change to the physics

Run once; the result is committed and only read at run time. ``--resettle`` keeps every layout's drop poses,
simulates and checks it again and records where it settles now; only a layout that fails a check is resampled.
Each candidate layout is sampled (``ood_bench.benchmark.layouts``), then simulated in the real env: it is rejected if
objects start overlapping, if any object settles more than 3 cm from where it was dropped or off the table, if
anything moves more than 1 cm while the robot is placed and ten zero actions are applied, or if less than 30% of
the target stays visible in the first overhead frame (compared with the same episode without distractors).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ood_bench.benchmark import assets, catalogue, protocol, suites  # noqa: E402
from ood_bench.benchmark.episode import EpisodeSpec, PlacedObject  # noqa: E402
from ood_bench.benchmark.layouts import Candidate, rested_extents, sample_layout  # noqa: E402

MIN_VISIBLE = 0.30
MAX_VISIBLE = 0.92  # above this the "occluder" hides too little: resample (accepted in the last tries)
MAX_SETTLE_SHIFT = 0.03
MAX_START_MOTION = 0.01
STILL_STEPS = 10  # zero actions after the robot is placed: 3.3 s, an approach's length
MAX_TARGET_SHIFT = 0.005


def candidate_pool(targets) -> list[Candidate]:
    """Every catalogue object but the suite's targets and those marked ``distractor: false``."""
    pool = []
    targets = set(targets)
    for oid, model in catalogue.catalogue().items():
        if oid in targets or not model.distractor:
            continue
        radius, height = rested_extents(assets.object_files(model)["half_extents"], model.rest_quat)
        pool.append(Candidate(oid, radius, model.kind, model.source == "simpler", height=height,
                              rest_quat=model.rest_quat))
    return pool


def check(env, spec: EpisodeSpec, baseline: dict, lenient: bool = False) -> tuple[bool, str, dict]:
    obs, _ = env.reset(options={"episode": spec})
    settled = {k: v.astype(float) for k, v in env.settled_poses.items()}
    names = [env.target.name] + [a.name for a in env.distractor_actors]
    # the target must settle where it settles alone; each distractor near where it was dropped, on the table
    if np.linalg.norm(settled[names[0]][:3] - baseline["target_pose"][:3]) > MAX_TARGET_SHIFT:
        return False, "the distractors moved the target", {}
    for name, p in zip(names[1:], spec.distractors):
        pose = settled[name]
        if np.linalg.norm(pose[:2] - np.asarray(p.xy)) > MAX_SETTLE_SHIFT or pose[2] < protocol.table_height():
            return False, f"{name} settled {np.linalg.norm(pose[:2] - np.asarray(p.xy)):.3f} m away or off the table", {}
    visible = env.target_pixel_count(obs) / max(baseline["pixels"], 1)
    for _ in range(STILL_STEPS):  # a round object still rolling after SIMPLER's settling is rejected too
        env.step(np.zeros(7))
        for name in names:
            now = env.actor_pose(name)
            if np.linalg.norm(now[:3] - settled[name][:3]) > MAX_START_MOTION:
                return False, f"{name} moved when the robot was placed", {}
    if visible < MIN_VISIBLE:
        return False, f"target only {visible:.0%} visible", {}
    if visible > MAX_VISIBLE and not lenient:
        return False, f"target {visible:.0%} visible: the occluder does not occlude", {}
    return True, "ok", dict(settled={k: [round(float(x), 6) for x in v] for k, v in settled.items()},
                            target_visible_fraction=round(float(visible), 3))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=20240915)
    parser.add_argument("--only", nargs="*", default=None)
    parser.add_argument("--suite", default="distractor", help="a suite with layouts in scenes/suites.yaml")
    parser.add_argument("--out", type=Path, help="default: the suite's layouts file in scenes/")
    parser.add_argument("--tries", type=int, default=24)
    parser.add_argument("--resettle", action="store_true",
                        help="keep the committed drop poses: re-check and re-record the settled poses, resample failures")
    args = parser.parse_args()
    args.out = args.out or ROOT / "scenes" / suites.suites_file()["suites"][args.suite]["layouts"]

    from ood_bench.sim.env import PickEnv

    pool = candidate_pool(catalogue.ood_targets())
    spec_single = {e.id: e for e in suites.expand(args.suite, with_distractors=False)}  # target alone
    out = {"about": "Distractor layouts of the OOD 'distractor' setting, generated by "
                    "scripts/generate_distractor_layouts.py and checked in simulation. xy and quat (wxyz) are the "
                    "drop poses; 'settled' the poses [x, y, z, qw, qx, qy, qz] after SIMPLER's settling.",
           "seed": args.seed, "episodes": {}}
    if args.out.exists() and (args.only or args.resettle):
        out = json.loads(args.out.read_text())
    committed = {e.id: e for e in suites.expand(args.suite)} if args.resettle else {}
    env = PickEnv()
    rng = np.random.default_rng(args.seed)
    baseline: dict[tuple, dict] = {}
    t0 = time.time()
    for eid, single in spec_single.items():
        if args.only and eid not in args.only:
            continue
        target = single.target
        model = catalogue.get(target)
        half = assets.object_files(model)["half_extents"]
        key = (target, single.spec.target.xy, single.robot_texture)
        if key not in baseline:
            obs, _ = env.reset(options={"episode": single.spec})
            baseline[key] = dict(pixels=env.target_pixel_count(obs), target_pose=env.settled_poses[target].astype(float))
        if eid in committed:
            ok, why, extra = check(env, committed[eid].spec, baseline[key], lenient=True)
            if ok:
                out["episodes"][eid].update(extra)
                print(f"{eid}: committed layout re-settled, target {extra['target_visible_fraction']:.0%} visible "
                      f"[{time.time() - t0:.0f} s]", flush=True)
                continue
            print(f"{eid}: committed layout rejected ({why}), resampling", flush=True)
        for attempt in range(args.tries):
            layout = sample_layout(rng, env.scene_geometry(), single.spec.target.xy, float(max(half[0], half[1])),
                                   model.kind, pool, target_height=float(2 * half[2]))
            if layout is None:
                print(f"{eid}: sampler found no free spot", flush=True)
                continue
            distractors = tuple(PlacedObject(p.object_id, tuple(round(float(v), 4) for v in p.xy),
                                             tuple(round(v, 6) for v in p.quat())) for p in layout)
            spec = EpisodeSpec(target=single.spec.target, robot_texture=single.robot_texture,
                               orientation=single.spec.orientation, distractors=distractors, episode_id=eid)
            ok, why, extra = check(env, spec, baseline[key], lenient=attempt >= args.tries // 2)
            if ok:
                out["episodes"][eid] = dict(
                    target=target,
                    distractors=[dict(object_id=d.object_id, xy=list(d.xy), quat=list(d.quat), role=p.role)
                                 for d, p in zip(distractors, layout)],
                    attempts=attempt + 1, **extra)
                print(f"{eid}: {len(layout)} distractors ({', '.join(p.object_id for p in layout)}), "
                      f"target {extra['target_visible_fraction']:.0%} visible, attempt {attempt + 1} "
                      f"[{time.time() - t0:.0f} s]", flush=True)
                break
            print(f"{eid}: rejected ({why})", flush=True)
        else:
            raise SystemExit(f"{eid}: no valid layout in {args.tries} tries")
    out["episodes"] = dict(sorted(out["episodes"].items()))
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out} ({len(out['episodes'])} layouts)")


if __name__ == "__main__":
    main()
