"""The policy's image pipeline applied to a rendered sample, and the depth each patch must predict.

OpenVLA's adapter (SimplerEnv's) squashes the whole 640x512 frame to 224x224 with ``cv2.INTER_AREA`` and its
processor normalises it per encoder; a ViT with 14-pixel patches then sees a 16x16 grid in which every patch covers
exactly a 40x32-pixel block of the frame. The probe's targets follow the same geometry: the depth is area-averaged
in log space (over the pixels that hit geometry) into the same grid, so patch (i, j) is regressed on the depth of
exactly the pixels it saw. The DPT head's dense targets are the same at 4x the grid (64x64).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

VALID_FRACTION = 0.5  # a cell counts where at least this share of its pixels hit geometry
RENDERED_FRACTION = 0.5  # ... and belongs to the "rendered" region where at least this share shows robot or objects
DENSE_FACTOR = 4


def resize_area(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The OpenVLA adapter's resize (``ood_bench.policies.conversions.resize_area``): (width, height)."""
    from ...policies.conversions import resize_area as adapter_resize

    return adapter_resize(image, size)


def area_mean(values: np.ndarray, weights: np.ndarray, grid: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Weighted area average of ``values`` into a (rows, cols) grid, and the mean weight of each cell."""
    import cv2

    rows, cols = grid
    w = weights.astype(np.float32)
    total = cv2.resize(np.ascontiguousarray(values * w, dtype=np.float32), (cols, rows), interpolation=cv2.INTER_AREA)
    share = cv2.resize(np.ascontiguousarray(w), (cols, rows), interpolation=cv2.INTER_AREA)
    return np.where(share > 0, total / np.maximum(share, 1e-12), 0.0).astype(np.float32), share.astype(np.float32)


@dataclass
class Targets:
    """Per cell of a grid: mean log-depth, the share of pixels with depth, the share showing robot or objects."""

    log_depth: np.ndarray  # (rows, cols) float32
    valid: np.ndarray  # (rows, cols) bool
    rendered: np.ndarray  # (rows, cols) bool

    @classmethod
    def of(cls, sample: dict, grid: tuple[int, int]) -> "Targets":
        depth = sample["depth"]
        has = depth > 0
        log_depth, share = area_mean(np.log(np.where(has, depth, 1.0)), has, grid)
        rendered, _ = area_mean(sample["rendered"].astype(np.float32), np.ones_like(has), grid)
        valid = share >= VALID_FRACTION
        return cls(log_depth, valid, valid & (rendered >= RENDERED_FRACTION))


def log_depth_image(sample: dict, size: tuple[int, int]) -> np.ndarray:
    """The log-depth the encoder's pixels see: the depth through the pipeline's resize (width, height), pixels
    without depth filled with the mean (the control encoder reads it)."""
    depth = sample["depth"]
    has = depth > 0
    import cv2

    filled = np.where(has, np.log(np.where(has, depth, 1.0)), np.log(depth[has]).mean() if has.any() else 0.0)
    return cv2.resize(filled.astype(np.float32), tuple(int(s) for s in size), interpolation=cv2.INTER_AREA)
