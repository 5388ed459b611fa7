"""The overhead frame at SIMPLER's recorded state: ours against SIMPLER's own frame of that state.

SIMPLER's renderer (SAPIEN 2.2.2) drew 8 episodes of its scripted grasps at 7 steps each
(``simpler_frames.{json,npz}``: frames, actor segmentation and states). Putting our scene into exactly those states (robot qpos by
joint name, can pose) and rendering isolates what the renderer shows differently from what the physics does.

The compact copy kept with the tests (``tests/data/simpler_frames.npz``, made by ``compact``) stores, per frame,
SIMPLER's robot and object pixels as a lossless WebP image (the green screen's pixels transparent) and the SHA-256 of SIMPLER's
whole frame: the whole frame is the overlay where the PNG is transparent, and the hash proves that our overlay
gives SIMPLER's background to the bit.

    python -m fidelity.frames [--reference tests/data/simpler_frames.npz] [--json]
    python -m fidelity.frames compact SHARED_REFERENCE_DIR [--out tests/data/simpler_frames.npz]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

DEFAULT_REFERENCE = Path(__file__).resolve().parent.parent / "tests" / "data" / "simpler_frames.npz"
SIMPLER_ARENA_ID = 38  # SIMPLER's actor id of the arena, the pixels its green screen replaces
OFF_LEVELS = 16  # a pixel counts as visibly off when a channel differs by more than this many grey levels


@dataclass(frozen=True)
class ReferenceFrame:
    episode: str
    orientation: str
    robot_texture: str
    xy: tuple
    step: int
    state: dict  # qpos by joint name, obj_p, obj_q (world, wxyz)
    foreground: np.ndarray  # H x W x 4 uint8: SIMPLER's robot and object pixels, alpha 0 where the green screen is
    sha256: str  # of SIMPLER's whole H x W x 3 frame

    def simpler_frame(self, overlay: np.ndarray) -> np.ndarray:
        keep = self.foreground[..., 3:] > 0
        return np.where(keep, self.foreground[..., :3], overlay)

    @property
    def foreground_mask(self) -> np.ndarray:
        return self.foreground[..., 3] > 0


@dataclass
class FrameComparison:
    episode: str
    step: int
    psnr_db: float  # whole image
    psnr_foreground_db: float  # robot and object pixels (SIMPLER's or ours)
    foreground_mean_abs: float  # grey levels, over robot and object pixels
    off_fraction: float  # of the whole image, a channel more than OFF_LEVELS away


def whole_frame_sha256(reference, overlay: np.ndarray) -> str:
    """SHA-256 of SIMPLER's whole frame rebuilt from its kept pixels over our overlay (equals ``reference.sha256``
    exactly when our green screen gives SIMPLER's background to the bit)."""
    return hashlib.sha256(np.ascontiguousarray(reference.simpler_frame(overlay)).tobytes()).hexdigest()


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
    d = (a.astype(np.float64) - b.astype(np.float64)) ** 2
    mse = float(d[mask].mean() if mask is not None else d.mean()) if (mask is None or mask.any()) else 0.0
    return float("inf") if mse == 0 else 10 * np.log10(255.0 ** 2 / mse)


def compare(ours: np.ndarray, simpler: np.ndarray, foreground: np.ndarray, episode="", step=0) -> FrameComparison:
    abs_diff = np.abs(ours.astype(np.int16) - simpler.astype(np.int16))
    return FrameComparison(episode=episode, step=step, psnr_db=psnr(ours, simpler),
                           psnr_foreground_db=psnr(ours, simpler, foreground),
                           foreground_mean_abs=float(abs_diff[foreground].mean()) if foreground.any() else 0.0,
                           off_fraction=float((abs_diff.max(-1) > OFF_LEVELS).mean()))


def encode_rgba(rgba: np.ndarray) -> np.ndarray:
    """Lossless WebP (40% smaller than PNG here): exact wherever alpha is not 0."""
    import cv2

    ok, buf = cv2.imencode(".webp", cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA), [cv2.IMWRITE_WEBP_QUALITY, 101])
    assert ok
    return buf.reshape(-1)


def decode_rgba(buf: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_UNCHANGED), cv2.COLOR_BGRA2RGBA)


def compact(shared_reference: Path, out: Path = DEFAULT_REFERENCE) -> Path:
    """Write the compact copy of ``simpler_frames.{json,npz}`` from the shared reference folder."""
    meta = json.loads((Path(shared_reference) / "simpler_frames.json").read_text())
    frames = np.load(Path(shared_reference) / "simpler_frames.npz")
    arrays, episodes = {}, []
    for e in meta["episodes"]:
        images, seg = frames[e["name"]], frames[e["name"] + "__seg"]
        for k, step in enumerate(meta["steps"]):
            alpha = np.where(seg[k] == SIMPLER_ARENA_ID, 0, 255).astype(np.uint8)[..., None]
            rgba = np.concatenate([np.where(alpha > 0, images[k], 0), alpha], axis=-1).astype(np.uint8)
            arrays[f"{e['name']}/{step}"] = encode_rgba(rgba)
            arrays[f"{e['name']}/{step}/sha256"] = np.frombuffer(
                hashlib.sha256(np.ascontiguousarray(images[k]).tobytes()).hexdigest().encode(), dtype=np.uint8)
        episodes.append({k: e[k] for k in ("name", "orientation", "urdf_version", "xy", "states")})
    index = dict(note=meta["note"], steps=meta["steps"], episodes=episodes)
    arrays["index.json"] = np.frombuffer(json.dumps(index).encode(), dtype=np.uint8)
    np.savez(out, **arrays)
    return Path(out)


def load_reference(path: Path | str = DEFAULT_REFERENCE) -> list[ReferenceFrame]:
    data = np.load(path)
    index = json.loads(data["index.json"].tobytes())
    out = []
    for e in index["episodes"]:
        for k, step in enumerate(index["steps"]):
            out.append(ReferenceFrame(
                episode=e["name"], orientation=e["orientation"], robot_texture=e["urdf_version"] or "none",
                xy=tuple(e["xy"]), step=step, state=e["states"][k], foreground=decode_rgba(data[f"{e['name']}/{step}"]),
                sha256=data[f"{e['name']}/{step}/sha256"].tobytes().decode()))
    return out


def put_in_state(env, state: dict) -> None:
    """Robot joints (by name) and the target's pose as SIMPLER recorded them; nothing is simulated."""
    import sapien

    robot = env.agent.robot
    robot.set_qpos(np.array([state["qpos"][joint.name] for joint in robot.active_joints]))
    env.target.set_pose(sapien.Pose(p=state["obj_p"], q=state["obj_q"]))


def render_at_states(frames: list[ReferenceFrame]):
    """Yield (reference frame, our frame at its state, our robot and object pixels, SIMPLER's whole frame)."""
    from ood_bench.benchmark.episode import coke_can_episode
    from ood_bench.sim.env import PickEnv

    env = None
    try:
        for i, ref in enumerate(frames):
            spec = coke_can_episode(ref.orientation, ref.xy, ref.robot_texture)
            if env is None:
                env = PickEnv(episode=spec)
            if i == 0 or (frames[i - 1].episode != ref.episode):
                env.reset(options={"episode": spec})
            put_in_state(env, ref.state)
            ours, ours_kept = env.overhead_frame()
            yield ref, ours[0].cpu().numpy(), ours_kept, ref.simpler_frame(env.overlay)
    finally:
        if env is not None:
            env.close()


def run(path: Path | str = DEFAULT_REFERENCE, episodes=None) -> list[FrameComparison]:
    frames = [f for f in load_reference(path) if not episodes or f.episode in episodes]
    out = []
    for ref, ours, ours_kept, simpler in render_at_states(frames):
        # robot and object pixels: SIMPLER's or ours (a link one renderer draws and the other cuts open counts)
        out.append(compare(ours, simpler, ref.foreground_mask | ours_kept, ref.episode, ref.step))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command")
    make = sub.add_parser("compact", help="write the compact copy of a folder holding simpler_frames.json and .npz")
    make.add_argument("shared_reference", type=Path)
    make.add_argument("--out", type=Path, default=DEFAULT_REFERENCE)
    parser.add_argument("--reference", type=Path, default=DEFAULT_REFERENCE)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.command == "compact":
        print(compact(args.shared_reference, args.out))
        return 0
    try:
        rows = run(args.reference)
    except (OSError, KeyError, ValueError) as error:
        print(f"fidelity.frames: cannot read the reference frames: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps([asdict(r) for r in rows]))
        return 0
    print(f"{'episode':<50} {'step':>4} {'PSNR dB':>8} {'robot+object dB':>16} {'mean |d|':>9} {'off>16':>7}")
    for r in rows:
        print(f"{r.episode:<50} {r.step:>4} {r.psnr_db:>8.2f} {r.psnr_foreground_db:>16.2f} "
              f"{r.foreground_mean_abs:>9.2f} {r.off_fraction:>7.4f}")
    worst = min(rows, key=lambda r: r.psnr_db)
    print(f"worst whole-image PSNR {worst.psnr_db:.2f} dB ({worst.episode} step {worst.step}); robot and object pixels "
          f"at most {max(r.foreground_mean_abs for r in rows):.2f} grey levels off on average")
    return 0


if __name__ == "__main__":
    sys.exit(main())
