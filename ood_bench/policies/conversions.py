"""Pure conversion steps between the models' inputs/outputs and the env's 7-D action.

Every step the SimplerEnv wrappers perform outside the network itself lives here, as a function
or a small state machine with no framework behind it (numpy; OpenCV and Pillow for the image
resizes, imported where used), so that each is unit-tested on hand-computed cases:

- rotations: Euler (roll, pitch, yaw) -> rotation vector; RT-1's raw rotation vector;
- unnormalisation: OpenVLA's BOUNDS_Q99, Octo's mean/std;
- the gripper: SimplerEnv's relative "sticky" gripper (Octo, OpenVLA), RT-1's small-value filter;
- Octo's image history and action ensemble;
- image resizes: OpenVLA 224x224 INTER_AREA, Octo 256x256 Lanczos-3 (TF or Pillow), RT-1 320x256
  resize-with-pad;
- prompt formatting: the raw instruction (SimplerEnv, ReVLA) or OpenVLA's template.

Image sizes are given as (width, height), as OpenCV and Pillow take them.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

# --- the action ------------------------------------------------------------------------------


def assemble_action(world_vector: Sequence[float], rot_axangle: Sequence[float], gripper: float) -> np.ndarray:
    """Concatenate the env action ``[world_vector(3), rot_axangle(3), gripper(1)]`` as float64 (7,)."""
    world = np.asarray(world_vector, dtype=np.float64).reshape(-1)
    rot = np.asarray(rot_axangle, dtype=np.float64).reshape(-1)
    if world.shape != (3,) or rot.shape != (3,):
        raise ValueError(f"world_vector and rot_axangle must have 3 values, got {world.shape} and {rot.shape}")
    action = np.concatenate([world, rot, [float(gripper)]])
    if not np.all(np.isfinite(action)):
        raise ValueError(f"non-finite action {action.tolist()}")
    return action


def rt1_axis_angle(rotation_delta: Sequence[float], eps: float = 1e-6) -> np.ndarray:
    """RT-1's ``rotation_delta`` is already a rotation vector; SimplerEnv rebuilds it as axis*angle.

    For |r| <= eps it uses the axis (0, 1, 0), so the result is (0, |r|, 0) there (numerically
    negligible, kept for fidelity).
    """
    r = np.asarray(rotation_delta, dtype=np.float64).reshape(3)
    angle = float(np.linalg.norm(r))
    axis = r / angle if angle > eps else np.array([0.0, 1.0, 0.0])
    return axis * angle


# --- unnormalisation -------------------------------------------------------------------------


def unnormalize_bounds_q99(
    normalized: Sequence[float],
    q01: Sequence[float],
    q99: Sequence[float],
    mask: Sequence[bool] | None = None,
) -> np.ndarray:
    """OpenVLA's BOUNDS_Q99 unnormalisation: ``0.5 * (a + 1) * (q99 - q01) + q01`` where mask is True.

    Dimensions whose mask is False (the gripper, in OpenVLA's statistics) pass through unchanged.
    A missing mask means every dimension is unnormalised, as in OpenVLA's ``predict_action``.
    """
    a = np.asarray(normalized, dtype=np.float64)
    low, high = np.asarray(q01, dtype=np.float64), np.asarray(q99, dtype=np.float64)
    keep = np.ones_like(a, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    return np.where(keep, 0.5 * (a + 1.0) * (high - low) + low, a)


def unnormalize_mean_std(normalized: Sequence[float], mean: Sequence[float], std: Sequence[float]) -> np.ndarray:
    """Octo's unnormalisation in SimplerEnv: ``a * std + mean`` on every dimension, gripper included."""
    return np.asarray(normalized, dtype=np.float64) * np.asarray(std, dtype=np.float64) + np.asarray(
        mean, dtype=np.float64
    )


# --- the gripper -----------------------------------------------------------------------------


class StickyGripper:
    """SimplerEnv's relative, sticky gripper for the Google robot (Octo and OpenVLA wrappers).

    The model predicts ``open`` in [0, 1] (1 = open). Each step:

    - ``rel = previous_open - open`` (0 at the first step), so about +1 closes, -1 opens;
    - if |rel| > threshold and the gripper is not sticky, it turns sticky and stores ``rel``;
    - while sticky the stored value is output instead, and counted; once it has been output
      ``num_repeat`` times, stickiness ends (the stored value becomes 0);
    - otherwise the output is ``rel``.

    ``previous_open`` follows the model on every step, sticky or not.
    """

    def __init__(self, num_repeat: int = 15, threshold: float = 0.5) -> None:
        if num_repeat < 1:
            raise ValueError("num_repeat must be >= 1")
        self.num_repeat = int(num_repeat)
        self.threshold = float(threshold)
        self.reset()

    def reset(self) -> None:
        self._previous_open: float | None = None
        self._sticky = False
        self._repeats = 0
        self._stored = 0.0

    def step(self, open_value: float) -> float:
        current = float(open_value)
        rel = 0.0 if self._previous_open is None else self._previous_open - current
        self._previous_open = current

        if abs(rel) > self.threshold and not self._sticky:
            self._sticky = True
            self._stored = rel
        if self._sticky:
            self._repeats += 1
            rel = self._stored
        if self._repeats == self.num_repeat:
            self._sticky = False
            self._repeats = 0
            self._stored = 0.0
        return rel


def deadband(value: float, threshold: float) -> float:
    """0 where |value| < threshold, else value (RT-1's small-action filter on the gripper, 1e-2)."""
    value = float(value)
    return 0.0 if abs(value) < threshold else value


# --- Octo's image history and action ensemble ------------------------------------------------


class FrameHistory:
    """The last ``horizon`` frames and their pad mask, as SimplerEnv's Octo wrapper feeds them.

    The history is not pre-filled: the first step gives one frame with mask [1.], later steps
    ``horizon`` frames with mask all ones. The mask is float64, not bool (Octo expects floats).
    """

    def __init__(self, horizon: int) -> None:
        if horizon < 1:
            raise ValueError("horizon must be >= 1")
        self.horizon = int(horizon)
        self._frames: deque[np.ndarray] = deque(maxlen=self.horizon)

    def reset(self) -> None:
        self._frames.clear()

    def push(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Add a frame; return (frames (n, H, W, C), pad_mask (n,)) with n = min(steps, horizon)."""
        self._frames.append(np.asarray(frame))
        frames = np.stack(self._frames, axis=0)
        return frames, np.ones(len(self._frames), dtype=np.float64)


class ActionEnsembler:
    """Octo's temporal action ensemble (SimplerEnv ``ActionEnsembler``).

    Each step the model predicts a chunk of ``horizon`` future actions. The ensemble keeps the
    last ``horizon`` chunks; for the current step, the chunk predicted k steps ago contributes its
    k-th action. The predictions are averaged with weights ``exp(-temperature * i)``, i = 0 for
    the oldest chunk; temperature 0 (SimplerEnv's setting) is a uniform average.
    """

    def __init__(self, horizon: int = 4, temperature: float = 0.0) -> None:
        if horizon < 1:
            raise ValueError("horizon must be >= 1")
        self.horizon = int(horizon)
        self.temperature = float(temperature)
        self._chunks: deque[np.ndarray] = deque(maxlen=self.horizon)

    def reset(self) -> None:
        self._chunks.clear()

    def add(self, chunk: np.ndarray) -> np.ndarray:
        """Add this step's predicted chunk (horizon, D); return the ensembled action (D,)."""
        chunk = np.asarray(chunk, dtype=np.float64)
        if chunk.ndim != 2 or chunk.shape[0] != self.horizon:
            raise ValueError(f"expected a chunk of shape ({self.horizon}, D), got {chunk.shape}")
        self._chunks.append(chunk)
        n = len(self._chunks)
        # oldest chunk first: it was predicted n-1 steps ago, so its (n-1)-th action is for now
        predictions = np.stack([c[n - 1 - i] for i, c in enumerate(self._chunks)])
        weights = np.exp(-self.temperature * np.arange(n))
        weights /= weights.sum()
        return weights @ predictions


# --- images ----------------------------------------------------------------------------------


def _check_image(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected a uint8 (H, W, 3) image, got {image.dtype} {image.shape}")
    return image


def resize_area(image: np.ndarray, size: tuple[int, int] = (224, 224)) -> np.ndarray:
    """OpenVLA's resize in SimplerEnv: ``cv2.resize(image, size, interpolation=cv2.INTER_AREA)``."""
    import cv2

    return cv2.resize(_check_image(image), tuple(int(s) for s in size), interpolation=cv2.INTER_AREA)


LANCZOS_BACKENDS = ("lanczos", "lanczos_tf", "lanczos_pillow")  # the ``resize`` settings of Octo's config
LANCZOS_DESCRIPTIONS = {
    "tensorflow": "tf.image.resize lanczos3 antialias, rounded (SimplerEnv's)",
    "pillow": "Pillow LANCZOS (TensorFlow not importable; SimplerEnv: tf lanczos3 antialias)",
}


def lanczos_backend(setting: str = "lanczos") -> str:
    """Which library resizes for Octo: ``"tensorflow"`` or ``"pillow"``.

    ``lanczos`` takes TensorFlow whenever it imports (octo's environment has it) and Pillow otherwise;
    ``lanczos_tf`` and ``lanczos_pillow`` force one (``lanczos_tf`` fails without TensorFlow).
    """
    if setting == "lanczos_pillow":
        return "pillow"
    if setting not in ("lanczos", "lanczos_tf"):
        raise ValueError(f"unknown Lanczos resize {setting!r}; known: {', '.join(LANCZOS_BACKENDS)}")
    try:
        import tensorflow  # noqa: F401
    except ImportError:
        if setting == "lanczos_tf":
            raise
        return "pillow"
    return "tensorflow"


def resize_lanczos(image: np.ndarray, size: tuple[int, int] = (256, 256), backend: str = "pillow") -> np.ndarray:
    """Octo's resize to ``size`` (width, height) with a Lanczos-3 filter.

    ``backend="tensorflow"`` is SimplerEnv's call exactly: ``tf.image.resize(..., method="lanczos3",
    antialias=True)``, then round, clip and cast to uint8. ``backend="pillow"`` is the fallback where TF
    is not installed: Pillow's LANCZOS is the same filter (a = 3) and, like TF with ``antialias=True``,
    widens the kernel by the downscale factor (``cv2.INTER_LANCZOS4`` is a = 4 and aliases when shrinking).
    Pillow accumulates in fixed point on uint8 and TF in float32, so on a rendered frame pixels differ by
    a few grey levels (most by 0 or 1).
    """
    image = _check_image(image)
    width, height = (int(s) for s in size)
    if backend == "tensorflow":
        import tensorflow as tf

        resized = tf.image.resize(image, size=(height, width), method="lanczos3", antialias=True)
        return tf.cast(tf.clip_by_value(tf.round(resized), 0, 255), tf.uint8).numpy()
    if backend != "pillow":
        raise ValueError(f"unknown resize backend {backend!r}; known: tensorflow, pillow")
    from PIL import Image

    resized = Image.fromarray(image).resize((width, height), Image.Resampling.LANCZOS)
    return np.asarray(resized, dtype=np.uint8)


def resize_with_pad(image: np.ndarray, size: tuple[int, int] = (320, 256)) -> np.ndarray:
    """RT-1's resize: ``tf.image.resize_with_pad`` (bilinear, no antialias), then ``tf.cast`` to uint8.

    The image is scaled to fit inside ``size`` keeping its aspect ratio and centred with zero
    padding, as TF does. SimplerEnv's 640x512 camera and RT-1's 320x256 input have the same aspect
    ratio (1.25), so there it is a plain 2x bilinear downscale. The float result is truncated
    towards zero, not rounded, because that is what ``tf.cast`` does.
    """
    import cv2

    image = _check_image(image)
    target_w, target_h = (int(s) for s in size)
    height, width = image.shape[:2]
    ratio = max(width / target_w, height / target_h)
    resized_w, resized_h = math.floor(width / ratio), math.floor(height / ratio)
    pad_left = max(0, math.floor((target_w - width / ratio) / 2))
    pad_top = max(0, math.floor((target_h - height / ratio) / 2))

    # OpenCV's float bilinear uses half-pixel centres, as tf.image.resize does (TF 2).
    resized = cv2.resize(image.astype(np.float32), (resized_w, resized_h), interpolation=cv2.INTER_LINEAR)
    out = np.zeros((target_h, target_w, 3), dtype=np.float32)
    out[pad_top : pad_top + resized_h, pad_left : pad_left + resized_w] = resized
    return np.clip(out, 0, 255).astype(np.uint8)  # truncation, like tf.cast


# --- prompts ---------------------------------------------------------------------------------

PROMPT_FORMATS = ("raw", "openvla_template")
OPENVLA_TEMPLATE = "In: What action should the robot take to {instruction}?\nOut:"


def format_prompt(instruction: str, prompt_format: str = "raw") -> str:
    """The text given to the model.

    ``raw``: the instruction itself ("pick coke can"), which is what SimplerEnv's OpenVLA wrapper
    and the ReVLA evaluation pass. ``openvla_template``: OpenVLA's documented prompt,
    ``In: What action should the robot take to {instruction.lower()}?\\nOut:``.
    """
    if prompt_format == "raw":
        return instruction
    if prompt_format == "openvla_template":
        return OPENVLA_TEMPLATE.format(instruction=instruction.lower())
    raise ValueError(f"unknown prompt format {prompt_format!r}; known: {', '.join(PROMPT_FORMATS)}")
