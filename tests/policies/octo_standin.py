"""STAND-IN for octo 1.0's ``OctoModel`` (octo-models/octo at 653c54a), not Octo itself.

Octo installs only from its git source, which this machine cannot reach, so the adapter is tested against
this stand-in, written from octo 1.0's ``octo/model/octo_model.py`` to enforce the inference API the
adapter relies on:

- ``OctoModel.load_pretrained(checkpoint_path, step=None)`` reads ``config.json``, the example batch and
  ``dataset_statistics.json`` (turned into numpy arrays) from the folder. (octo stores the example batch as
  flax msgpack; the stand-in keeps its shapes in ``example_batch.json``.)
- ``create_tasks(goals=None, texts=None)`` returns a task dict with ``pad_mask_dict`` and the tokenised
  ``language_instruction``.
- ``sample_actions(observations, tasks, pad_mask=None, train=False, argmax=False, sample_shape=(),
  rng=None, temperature=1.0)`` takes the pad mask from ``observations["pad_mask"]`` when none is passed
  (a KeyError otherwise, as in octo 1.0), checks the observations against the example batch from the
  third dimension on (an AssertionError, as octo's ``_verify_shapes``) and returns normalised actions of
  shape (batch, pred_horizon, action_dim).

Like octo's, it is written in jax (``sample_actions`` can be jitted and vmapped). Its "network" is arithmetic,
so tests can compute the expected actions: for the newest frame whose pad mask is 1, with R, G, B its mean
channels in [0, 1] and n = jax.random.normal(rng, (4, 7)) (the same noise for every row of a batch, as one key
gives one draw):

    chunk[i] = [R, G - 0.5, B, 0.1 * i, -0.1, 0.2, 1 - R] + 0.01 * n[i]

``Octo15Model`` is the same model with octo 1.5's API (``timestep_pad_mask``), for the refusal tests.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

PRED_HORIZON = 4
ACTION_DIM = 7


class OctoModel:
    pad_mask_key = "pad_mask"

    def __init__(self, config, example_batch, dataset_statistics):
        self.config = config
        self.example_batch = example_batch
        self.dataset_statistics = dataset_statistics

    @classmethod
    def load_pretrained(cls, checkpoint_path: str, step=None):
        if checkpoint_path.startswith("hf://"):
            raise OSError(f"stand-in: no hub download of {checkpoint_path}")
        folder = Path(checkpoint_path)
        config = json.loads((folder / "config.json").read_text())
        shapes = json.loads((folder / "example_batch.json").read_text())
        example_batch = {
            part: {key: np.zeros(shape, dtype=np.float32) for key, shape in entries.items()}
            for part, entries in shapes.items()
        }
        statistics = json.loads((folder / "dataset_statistics.json").read_text())
        statistics = jax.tree_util.tree_map(np.array, statistics, is_leaf=lambda x: not isinstance(x, dict))
        return cls(config, example_batch, statistics)

    def create_tasks(self, goals=None, texts=None):
        assert goals is not None or texts is not None
        tasks = {"pad_mask_dict": {}}
        if texts is not None:
            tokens = np.zeros((len(texts), 16), dtype=np.int32)
            for row, text in enumerate(texts):
                encoded = list(text.encode("utf-8"))[:16]
                tokens[row, : len(encoded)] = encoded
            tasks["language_instruction"] = {"input_ids": tokens, "attention_mask": (tokens > 0).astype(np.int32)}
            tasks["pad_mask_dict"]["language_instruction"] = np.ones(len(texts), dtype=bool)
        return tasks

    def _verify(self, observations, tasks, pad_mask):
        example = self.example_batch["observation"]
        for key, value in observations.items():
            if key not in example:
                continue  # octo only warns about extra keys
            if np.shape(value)[2:] != example[key].shape[2:]:
                raise AssertionError("observations does not match example batch.")
        images = observations["image_primary"]
        if images.dtype != np.uint8:
            raise AssertionError(f"image_primary must be uint8, got {images.dtype}")
        window = example["image_primary"].shape[1]
        if np.shape(images)[1] > window or np.shape(pad_mask) != np.shape(images)[:2]:
            raise AssertionError(f"pad mask {np.shape(pad_mask)} does not fit images {np.shape(images)} (window {window})")
        if "language_instruction" not in tasks or "pad_mask_dict" not in tasks:
            raise AssertionError("tasks must come from create_tasks")

    def _predict(self, observations, pad_mask, rng):
        if rng is None:
            raise TypeError("the diffusion action head needs an rng key")
        if np.shape(rng) != (2,) or rng.dtype != np.uint32:
            raise TypeError(f"rng must be a jax PRNG key, got {rng.dtype} {np.shape(rng)}")
        images = jnp.asarray(observations["image_primary"], dtype=jnp.float32) / 255.0  # (batch, window, H, W, 3)
        mask = jnp.asarray(pad_mask, dtype=bool)
        window = images.shape[1]
        newest = jnp.max(jnp.where(mask, jnp.arange(window), -1), axis=1)  # the newest frame with pad mask 1
        frames = jnp.take_along_axis(images, newest[:, None, None, None, None], axis=1)[:, 0]
        r, g, b = [frames[..., c].mean(axis=(1, 2)) for c in range(3)]  # (batch,)
        step = 0.1 * jnp.arange(PRED_HORIZON, dtype=jnp.float32)[None, :]
        ones = jnp.ones((images.shape[0], PRED_HORIZON), dtype=jnp.float32)
        rows = jnp.stack([r[:, None] * ones, (g - 0.5)[:, None] * ones, b[:, None] * ones, step * ones, -0.1 * ones,
                          0.2 * ones, (1.0 - r)[:, None] * ones], axis=-1)
        return rows + 0.01 * jax.random.normal(rng, (PRED_HORIZON, ACTION_DIM))

    def sample_actions(self, observations, tasks, pad_mask=None, train=False, argmax=False, sample_shape=(),
                       rng=None, temperature=1.0):
        if pad_mask is None:
            pad_mask = observations["pad_mask"]  # octo 1.0: KeyError: 'pad_mask' for 1.5-style observations
        self._verify(observations, tasks, pad_mask)
        self.last_window = np.shape(observations["image_primary"])[1]
        return self._predict(observations, pad_mask, rng)


class Octo15Model(OctoModel):
    """The same model with octo 1.5's ``sample_actions`` (``timestep_pad_mask``)."""

    pad_mask_key = "timestep_pad_mask"

    def sample_actions(self, observations, tasks, unnormalization_statistics=None, normalization_type=None,
                       timestep_pad_mask=None, train=False, argmax=False, sample_shape=(), rng=None, temperature=1.0):
        if timestep_pad_mask is None:
            timestep_pad_mask = observations["timestep_pad_mask"]
        self._verify(observations, tasks, timestep_pad_mask)
        return self._predict(observations, timestep_pad_mask, rng)


def write_checkpoint(folder: Path, pad_mask_key: str = "pad_mask") -> Path:
    """A checkpoint folder the stand-in loads: Octo's config, example batch shapes and statistics."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "config.json").write_text(json.dumps({"model": {"heads": {"action": {"pred_horizon": PRED_HORIZON}}}}))
    (folder / "example_batch.json").write_text(json.dumps({
        "observation": {"image_primary": [1, 2, 256, 256, 3], pad_mask_key: [1, 2]},
        "task": {"language_instruction": [1, 16]},
    }))
    statistics = {
        "fractal20220817_data": {"action": {"mean": [0.01, -0.02, 0.03, 0.0, 0.05, -0.05, 0.0],
                                            "std": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 1.0]}},
        "bridge_dataset": {"action": {"mean": [0.0] * 7, "std": [1.0] * 7}},
    }
    (folder / "dataset_statistics.json").write_text(json.dumps(statistics))
    return folder
