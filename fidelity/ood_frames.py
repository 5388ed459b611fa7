"""The overhead frame with the YCB targets and the distractors: ours against SIMPLER's renderer on the same meshes.

``fidelity.frames`` compares the coke-can frames that SIMPLER itself recorded. The OOD episodes' objects have no
SIMPLER frames to record, so this puts SIMPLER's renderer (SAPIEN 2.2.2, driven by ``fidelity/simpler/
render_states.py`` in an environment with a user's own SIMPLER install) on *our* prepared meshes and textures:
the scripted oracle runs a few OOD episodes here, the robot's joints and every object's pose are kept at a few
steps, SIMPLER renders each such state with the same meshes added to its visual-matching scene, and our env
renders the same state. What differs is the renderer alone (materials as each one reads them from the mesh files,
lights, camera, green screen).

The compact copy kept with the tests (``tests/data/simpler_ood_frames.npz``) stores, per frame, SIMPLER's robot
and object pixels (lossless WebP, the green screen's pixels transparent), the pixels of its objects, the SHA-256
of its whole frame and the state.

    python -m fidelity.ood_frames [--json]                                      # compare with the kept copy
    python -m fidelity.ood_frames record --simpler-python PYTHON [--out FILE]   # re-record SIMPLER's side
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from fidelity.frames import FrameComparison, compare, decode_rgba, encode_rgba

DEFAULT_REFERENCE = Path(__file__).resolve().parent.parent / "tests" / "data" / "simpler_ood_frames.npz"
HARNESS = Path(__file__).resolve().parent / "simpler" / "render_states.py"
# every OOD target alone and among distractors, across the four robot textures
EPISODES = ("single/pear/006", "single/mustard_bottle/013", "single/tomato_soup_can/027", "single/pear/020",
            "distractor/pear/013", "distractor/mustard_bottle/006", "distractor/tomato_soup_can/020",
            "distractor/mustard_bottle/027")
STEPS = (0, 12, 36)  # the start, the approach and the lift of the oracle's episodes


@dataclass(frozen=True)
class OodReferenceFrame:
    episode: str
    step: int
    state: dict  # robot_texture, qpos by joint name, objects: [{name, object_id, pose}]
    foreground: np.ndarray  # H x W x 4: SIMPLER's robot and object pixels, alpha 0 where the green screen is
    objects: np.ndarray  # H x W bool: SIMPLER's pixels of the objects
    sha256: str  # of SIMPLER's whole frame

    def simpler_frame(self, overlay: np.ndarray) -> np.ndarray:
        return np.where(self.foreground[..., 3:] > 0, self.foreground[..., :3], overlay)


@dataclass
class OodFrameComparison(FrameComparison):
    psnr_objects_db: float = 0.0  # over the objects' pixels (SIMPLER's or ours)
    objects_mean_abs: float = 0.0  # grey levels, over the objects' pixels


def _object_pose(env, actor) -> list[float]:
    return [float(v) for v in env.actor_pose(actor.name)]


def capture_state(env, episode_id: str, step: int) -> dict:
    """The robot's joints and every object's pose now, by name, as the harness and ``put_in_state`` read them."""
    robot = env.agent.robot
    qpos = robot.get_qpos()[0].cpu().numpy()
    ids = env.episode.object_ids
    actors = [env.target] + env.distractor_actors
    return dict(episode=episode_id, step=step, robot_texture=env.episode.robot_texture,
                qpos={j.name: float(q) for j, q in zip(robot.active_joints, qpos)},
                objects=[dict(name=a.name, object_id=i, pose=_object_pose(env, a)) for a, i in zip(actors, ids)])


def record_states(episode_ids=EPISODES, steps=STEPS) -> list[dict]:
    """Roll the scripted oracle out on each episode (physics only) and keep the state at ``steps``."""
    from ood_bench.benchmark.records import STATE_OBS_MODE
    from ood_bench.benchmark.suites import find_episode
    from ood_bench.policies.registry import make_policy
    from ood_bench.sim.env import PickEnv

    env, policy, states = PickEnv(obs_mode=STATE_OBS_MODE), make_policy("scripted"), []
    try:
        for episode_id in episode_ids:
            episode = find_episode(episode_id)
            env.reset(options={"episode": episode.spec})
            policy.reset(episode.prompt)
            for step in range(max(steps) + 1):
                if step in steps:
                    states.append(capture_state(env, episode_id, step))
                observation = dict(instruction=episode.prompt, step=step, episode_index=episode.grid_index,
                                   state=env.privileged_state())
                env.step(policy.act(observation))
    finally:
        env.close()
    return states


def harness_request(states: list[dict]) -> dict:
    """The states as ``render_states.py`` reads them: each object as its visual mesh file, scale and pose."""
    from ood_bench.benchmark import assets, catalogue

    def mesh(obj):
        files = assets.object_files(catalogue.get(obj["object_id"]))
        return dict(name=obj["name"], visual=str(files["visual"]), scale=files["scale"], pose=obj["pose"])

    return dict(frames=[dict(robot_texture="" if s["robot_texture"] == "none" else s["robot_texture"],
                             qpos=s["qpos"], can_pose=None, meshes=[mesh(o) for o in s["objects"]])
                        for s in states])


def render_in_simpler(states: list[dict], simpler_python: str) -> dict[str, np.ndarray]:
    """SIMPLER's frames of ``states``: ``rgb``, ``kept`` and ``objects`` arrays from the harness."""
    with tempfile.TemporaryDirectory() as tmp:
        request, out = Path(tmp) / "states.json", Path(tmp) / "frames.npz"
        request.write_text(json.dumps(harness_request(states)))
        subprocess.run([simpler_python, str(HARNESS), str(request), str(out)], check=True)
        with np.load(out) as data:
            return {k: data[k] for k in data.files}


def write_reference(states: list[dict], simpler: dict[str, np.ndarray], out: Path = DEFAULT_REFERENCE) -> Path:
    arrays = {}
    for k, state in enumerate(states):
        key = f"{state['episode']}/{state['step']}"
        alpha = np.where(simpler["kept"][k], 255, 0).astype(np.uint8)[..., None]
        rgba = np.concatenate([np.where(alpha > 0, simpler["rgb"][k], 0), alpha], axis=-1).astype(np.uint8)
        arrays[key] = encode_rgba(rgba)
        arrays[key + "/objects"] = np.packbits(simpler["objects"][k])
        arrays[key + "/sha256"] = np.frombuffer(
            hashlib.sha256(np.ascontiguousarray(simpler["rgb"][k]).tobytes()).hexdigest().encode(), dtype=np.uint8)
    index = dict(note="SIMPLER's renderer (ManiSkill2_real2sim, SAPIEN 2.2.2, on lavapipe) on ood-bench's meshes "
                      "at the scripted oracle's states; made by python -m fidelity.ood_frames record",
                 states=states)
    arrays["index.json"] = np.frombuffer(json.dumps(index).encode(), dtype=np.uint8)
    np.savez(out, **arrays)
    return Path(out)


def load_reference(path: Path | str = DEFAULT_REFERENCE) -> list[OodReferenceFrame]:
    data = np.load(path)
    out = []
    for state in json.loads(data["index.json"].tobytes())["states"]:
        key = f"{state['episode']}/{state['step']}"
        foreground = decode_rgba(data[key])
        objects = np.unpackbits(data[key + "/objects"])[: foreground[..., 0].size].reshape(foreground.shape[:2])
        out.append(OodReferenceFrame(episode=state["episode"], step=state["step"], state=state,
                                     foreground=foreground, objects=objects.astype(bool),
                                     sha256=data[key + "/sha256"].tobytes().decode()))
    return out


def put_in_state(env, state: dict) -> None:
    """Robot joints (by name) and every object's pose as kept; nothing is simulated."""
    import sapien

    robot = env.agent.robot
    robot.set_qpos(np.array([state["qpos"][joint.name] for joint in robot.active_joints]))
    actors = {a.name: a for a in [env.target] + env.distractor_actors}
    for obj in state["objects"]:
        actors[obj["name"]].set_pose(sapien.Pose(p=obj["pose"][:3], q=obj["pose"][3:]))


def object_pixels(env) -> np.ndarray:
    """Where our last rendered overhead frame shows an object (not the robot)."""
    from ood_bench.sim.robot import CAMERA_UID

    seg = env.scene.sensors[CAMERA_UID].get_obs(rgb=False, depth=False, position=False, segmentation=True)
    ids = [np.ravel(a.per_scene_id.cpu().numpy()) for a in [env.target] + env.distractor_actors]
    return np.isin(seg["segmentation"][0, ..., 0].cpu().numpy(), np.concatenate(ids))


def compare_objects(row: FrameComparison, ours: np.ndarray, simpler: np.ndarray, objects: np.ndarray):
    from fidelity.frames import psnr

    abs_diff = np.abs(ours.astype(np.int16) - simpler.astype(np.int16))
    return OodFrameComparison(**asdict(row), psnr_objects_db=psnr(ours, simpler, objects),
                              objects_mean_abs=float(abs_diff[objects].mean()) if objects.any() else 0.0)


def run(path: Path | str = DEFAULT_REFERENCE) -> list[OodFrameComparison]:
    from ood_bench.benchmark.suites import find_episode
    from ood_bench.sim.env import PickEnv

    env, rows, current = None, [], None
    try:
        for ref in load_reference(path):
            spec = find_episode(ref.episode).spec
            if env is None:
                env = PickEnv(episode=spec)
            if ref.episode != current:
                env.reset(options={"episode": spec})
                current = ref.episode
            put_in_state(env, ref.state)
            ours, kept = env.overhead_frame()
            ours = ours[0].cpu().numpy()
            simpler = ref.simpler_frame(env.overlay)
            row = compare(ours, simpler, (ref.foreground[..., 3] > 0) | kept, ref.episode, ref.step)
            rows.append(compare_objects(row, ours, simpler, ref.objects | object_pixels(env)))
    finally:
        if env is not None:
            env.close()
    return rows


def print_table(rows: list[OodFrameComparison]) -> None:
    print(f"{'episode':<32} {'step':>4} {'PSNR dB':>8} {'robot+objects dB':>17} {'mean |d|':>9} "
          f"{'objects dB':>11} {'objects |d|':>12}")
    for r in rows:
        print(f"{r.episode:<32} {r.step:>4} {r.psnr_db:>8.2f} {r.psnr_foreground_db:>17.2f} "
              f"{r.foreground_mean_abs:>9.2f} {r.psnr_objects_db:>11.2f} {r.objects_mean_abs:>12.2f}")
    worst = min(rows, key=lambda r: r.psnr_db)
    print(f"worst whole-image PSNR {worst.psnr_db:.2f} dB ({worst.episode} step {worst.step}); robot and object "
          f"pixels at most {max(r.foreground_mean_abs for r in rows):.2f} grey levels off on average, the objects' "
          f"at most {max(r.objects_mean_abs for r in rows):.2f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command")
    record = sub.add_parser("record", help="render the oracle's states in SIMPLER's env and keep the compact copy")
    record.add_argument("--simpler-python", required=True, help="python of an environment with SIMPLER's env")
    record.add_argument("--out", type=Path, default=DEFAULT_REFERENCE)
    parser.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.command == "record":
        states = record_states()
        print(write_reference(states, render_in_simpler(states, args.simpler_python), args.out))
        return 0
    try:
        rows = run(args.reference)
    except (OSError, KeyError, ValueError) as error:
        print(f"fidelity.ood_frames: cannot read the reference frames: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps([asdict(r) for r in rows]))
    else:
        print_table(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
