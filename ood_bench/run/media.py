"""An episode's media: its first frame (a small JPEG), its H.264 video, images and contact sheets of frames."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np


def short_label(episode_id: str) -> str:
    """'distractor/mustard_bottle/012' -> 'D mustard 012', 'horizontal/042' -> 'horizontal 042'."""
    parts = episode_id.split("/")
    if len(parts) == 3:
        return f"{parts[0][0].upper()} {parts[1].split('_')[0]} {parts[2]}"
    return " ".join(parts)


def label(frame: np.ndarray, text: str) -> np.ndarray:
    out = frame.copy()
    for color, width in (((0, 0, 0), 3), ((255, 255, 255), 1)):
        cv2.putText(out, text, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, color, width, cv2.LINE_AA)
    return out


def contact_sheet(frames: list[np.ndarray], labels: list[str], columns: int = 9, scale: float = 0.25) -> np.ndarray:
    """A grid of downscaled frames, each labelled."""
    h, w = frames[0].shape[:2]
    size = (int(w * scale), int(h * scale))
    tiles = [label(cv2.resize(f, size, interpolation=cv2.INTER_AREA), t) for f, t in zip(frames, labels)]
    rows = int(np.ceil(len(tiles) / columns))
    blank = np.zeros_like(tiles[0])
    tiles += [blank] * (rows * columns - len(tiles))
    return np.vstack([np.hstack(tiles[r * columns:(r + 1) * columns]) for r in range(rows)])


def save_image(path: Path, rgb: np.ndarray) -> Path:
    """Write RGB as PNG or JPEG (by the file extension)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path


def save_thumbnail(path: Path, rgb: np.ndarray, scale: float = 0.5, quality: int = 85) -> Path:
    """Write a downscaled JPEG of an RGB frame atomically (a killed writer leaves no partial file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = rgb.shape[:2]
    small = cv2.resize(rgb, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(small, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise OSError(f"could not encode {path}")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data.tobytes())
    os.replace(tmp, path)
    return path


class EpisodeVideo:
    """H.264 mp4 (plays in browsers) of the overhead camera as the policy saw it, with the prompt and the
    step's grasp / lift state; encoded by imageio-ffmpeg's ffmpeg."""

    def __init__(self, path: Path, fps: int):
        self.cv2 = cv2
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.writer = None
        self.fps = fps

    def add(self, rgb: np.ndarray, prompt: str, step: int, info: dict | None):
        import imageio_ffmpeg

        cv2 = self.cv2
        frame = np.array(rgb, dtype=np.uint8, order="C")  # a copy: the text is drawn on it
        if self.writer is None:
            h, w = frame.shape[:2]
            self.writer = imageio_ffmpeg.write_frames(str(self.path), (w, h), fps=self.fps, codec="libx264",
                                                      pix_fmt_out="yuv420p", quality=None, ffmpeg_log_level="error",
                                                      output_params=["-crf", "23", "-preset", "veryfast"])
            self.writer.send(None)  # start ffmpeg
        state = "" if info is None else (f"grasped {'yes' if info['is_grasped'] else 'no'}  "
                                         f"lifted {'yes' if info['lifted_object'] else 'no'}  "
                                         f"success {'yes' if info['success'] else 'no'}")
        for text, y in ((prompt, 28), (f"step {step}  {state}", frame.shape[0] - 14)):
            cv2.putText(frame, text, (10, y), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 4, cv2.LINE_AA)
            cv2.putText(frame, text, (10, y), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 1, cv2.LINE_AA)
        self.writer.send(frame)

    def close(self):
        if self.writer is not None:
            self.writer.close()
