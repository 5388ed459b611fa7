"""The probe's figure, as the paper's Fig. 3: per row one held-out scene, its input image as the encoder sees it
(the adapter's 224x224), the ground-truth depth, and each probed encoder's prediction; one colour scale per row
(near bright, far dark). Pillow only, so it is drawn in any environment the probe runs in."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# a perceptual ramp (dark violet -> blue -> teal -> green -> yellow), interpolated linearly
RAMP = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=np.float64)
TILE, LABEL, MARGIN = 160, 18, 4


def colourise(log_depth: np.ndarray, low: float, high: float) -> np.ndarray:
    """uint8 RGB of a log-depth map: ``low`` (near) bright, ``high`` (far) dark."""
    t = 1.0 - np.clip((np.asarray(log_depth, np.float64) - low) / max(high - low, 1e-6), 0.0, 1.0)
    position = t * (len(RAMP) - 1)
    index = np.minimum(position.astype(int), len(RAMP) - 2)
    frac = (position - index)[..., None]
    return np.round(RAMP[index] * (1 - frac) + RAMP[index + 1] * frac).astype(np.uint8)


def _tile(image: np.ndarray):
    from PIL import Image

    picture = Image.fromarray(np.asarray(image, dtype=np.uint8))
    return picture.resize((TILE, TILE), Image.NEAREST if picture.width < TILE else Image.BILINEAR)


def draw_figure(path: Path, rows: list[dict], columns: list[str]) -> Path:
    """``rows``: dicts with ``label``, ``rgb`` (uint8), ``truth`` (log-depth) and ``predictions`` (log-depth maps in
    ``columns`` order, None where an encoder has no prediction for the row)."""
    from PIL import Image, ImageDraw

    names = ["input", "ground truth", *columns]
    width = MARGIN + len(names) * (TILE + MARGIN)
    height = LABEL + len(rows) * (TILE + LABEL + MARGIN) + MARGIN
    canvas = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(canvas)
    for c, name in enumerate(names):
        draw.text((MARGIN + c * (TILE + MARGIN) + 2, 3), name[:26], fill="black")
    for r, row in enumerate(rows):
        top = LABEL + r * (TILE + LABEL + MARGIN)
        draw.text((MARGIN + 2, top + 2), row["label"][:100], fill="black")
        truth = row["truth"]
        low, high = np.percentile(truth, 2), np.percentile(truth, 98)
        tiles = [row["rgb"], colourise(truth, low, high)]
        tiles += [None if p is None else colourise(p, low, high) for p in row["predictions"]]
        for c, tile in enumerate(tiles):
            x = MARGIN + c * (TILE + MARGIN)
            if tile is None:
                draw.rectangle([x, top + LABEL, x + TILE - 1, top + LABEL + TILE - 1], outline="grey")
                draw.text((x + 8, top + LABEL + TILE // 2), "not probed", fill="grey")
            else:
                canvas.paste(_tile(tile), (x, top + LABEL))
    path = Path(path)
    canvas.save(path)
    return path
