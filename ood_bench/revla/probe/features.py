"""Patch features of an encoder for every sample of a probe dataset, cached per sample (resumable).

Encoders:

- a policy's: ``--policy openvla`` (or ``revla-*``, any OpenVLA-family config, ``--checkpoint`` to override its
  checkpoint): the checkpoint's DINOv2 (``--backbone dino``) or SigLIP encoder rebuilt as a timm ViT from its
  config and its ``vision_backbone.*`` tensors (only those shards are downloaded), the image through the policy's
  own pipeline: the adapter's resize (``image_size``, INTER_AREA), then the checkpoint's processor (its
  normalisation; the 6 channels of the fused backbone split as OpenVLA's code splits them);
- a timm model: a timm id (pretrained weights through timm, built at the pipeline's 224 pixels as Prismatic builds
  it), or a timm model folder (config.json + weights); the same resize, then its own mean and std;
- controls, to calibrate the probe on these scenes: ``control:depth`` (random features of the patch's own log-depth:
  an encoder that carries depth), ``control:noise`` (features that carry nothing), ``control:position`` (the
  patch's position only: what the fixed camera alone gives away).

Features are the patch tokens of chosen blocks (``get_intermediate_layers``, no final norm, as OpenVLA reads its
backbone: the second-to-last block by default), as (layers, rows, cols, dim) float16 under
``<data>/features/<encoder>-<hash>/<sample>.npy``.
"""

from __future__ import annotations

import hashlib
import json
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RevlaError
from .targets import log_depth_image, resize_area

CONTROLS = ("depth", "noise", "position")
CONTROL_DIM, CONTROL_PATCH = 64, 14
PIPELINE_VERSION = 1


@dataclass
class Encoder:
    label: str
    identity: dict
    image_size: tuple[int, int]  # (width, height) the adapter resizes to
    patch: int
    layers: list[int]  # block indices read, in the order the heads use them (the probed block last)
    blocks: int = 0
    extract: Any = None  # (list of samples) -> (B, len(layers), rows, cols, dim) float32
    info: dict = field(default_factory=dict)

    @property
    def grid(self) -> tuple[int, int]:
        return self.image_size[1] // self.patch, self.image_size[0] // self.patch

    @property
    def key(self) -> str:
        digest = hashlib.sha1(json.dumps(self.identity, sort_keys=True).encode()).hexdigest()[:10]
        slug = "".join(c if c.isalnum() or c in "-_." else "-" for c in self.label)[:60]
        return f"{slug}-{digest}"


def head_layers(probed: int, head: str) -> list[int]:
    """The linear probe reads one block; the DPT head four, evenly spaced up to it (DPT's reassembly)."""
    return [probed] if head == "linear" else [int(round(probed * f)) for f in (0.25, 0.5, 0.75)] + [probed]


def parse_layer(layer: str, blocks: int, name: str) -> int:
    if layer == "penultimate":
        return max(blocks - 2, 0)
    if layer == "last":
        return blocks - 1
    try:
        index = int(layer)
    except ValueError:
        raise RevlaError(f"--layer must be penultimate, last or a block index, got {layer!r}") from None
    if not 0 <= index < blocks:
        raise RevlaError(f"--layer {index}: {name} has blocks 0..{blocks - 1}")
    return index


def control_encoder(name: str, seed: int, head: str, image_size=(224, 224)) -> Encoder:
    kind = name.removeprefix("control:")
    if kind not in CONTROLS:
        raise RevlaError(f"unknown control encoder {name!r}; known: {', '.join('control:' + c for c in CONTROLS)}")
    encoder = Encoder(f"control:{kind}", dict(kind="control", control=kind, seed=seed, dim=CONTROL_DIM,
                                               image_size=list(image_size), layers=head_layers(0, head),
                                               version=PIPELINE_VERSION),
                      tuple(image_size), CONTROL_PATCH, head_layers(0, head), blocks=1)
    rows, cols = encoder.grid
    rng = np.random.default_rng([seed, 7])
    projection = rng.standard_normal((CONTROL_PATCH * CONTROL_PATCH, CONTROL_DIM)) / CONTROL_PATCH

    def extract(samples):
        out = []
        for sample in samples:
            if kind == "depth":  # random features of the patch's own log-depth pixels
                image = log_depth_image(sample, image_size) - np.log(0.7)
                patches = image.reshape(rows, CONTROL_PATCH, cols, CONTROL_PATCH).transpose(0, 2, 1, 3)
                features = np.tanh(2.0 * patches.reshape(rows, cols, -1) @ projection)
            elif kind == "noise":
                noise = np.random.default_rng([seed, zlib.crc32(sample["id"].encode())])
                features = noise.standard_normal((rows, cols, CONTROL_DIM))
            else:
                features = np.eye(rows * cols).reshape(rows, cols, rows * cols)
            out.append(np.repeat(features[None].astype(np.float32), len(encoder.layers), axis=0))
        return np.stack(out)

    encoder.extract = extract
    return encoder


def vit_encoder(model, label: str, identity: dict, normalize, layer: str, head: str, image_size, device: str,
                batch_size: int) -> Encoder:
    """An encoder reading a timm ViT's patch tokens; ``normalize(list of uint8 images) -> (B, 3, H, W) tensor``."""
    import torch

    from ..encoders import require_patch_tokens

    require_patch_tokens(model, label)
    blocks = len(model.blocks)
    probed = parse_layer(layer, blocks, label)
    patch = int(np.ravel(model.patch_embed.patch_size)[0])
    size = tuple(int(v) for v in np.ravel(model.patch_embed.img_size))
    if size != (image_size[1], image_size[0]):
        raise RevlaError(f"{label} takes {size[1]}x{size[0]} images, the pipeline gives {image_size[0]}x{image_size[1]}")
    encoder = Encoder(label, dict(identity, layers=head_layers(probed, head), version=PIPELINE_VERSION),
                      tuple(image_size), patch, head_layers(probed, head), blocks=blocks)
    device = resolve_device(device)
    model = model.to(device).eval().float()
    unique = sorted(set(encoder.layers))
    rows, cols = encoder.grid

    def extract(samples):
        out = []
        for start in range(0, len(samples), batch_size):
            images = [resize_area(s["rgb"], image_size) for s in samples[start:start + batch_size]]
            with torch.inference_mode():
                tokens = model.get_intermediate_layers(normalize(images).to(device), n=set(unique), norm=False)
            by_block = dict(zip(unique, tokens))
            stacked = torch.stack([by_block[i] for i in encoder.layers], dim=1)  # (B, L, rows*cols, D)
            out.append(stacked.reshape(*stacked.shape[:2], rows, cols, -1).float().cpu().numpy())
        return np.concatenate(out)

    encoder.extract = extract
    encoder.info = dict(device=str(device), blocks=blocks, probed_block=probed, patch=patch,
                        dim=int(getattr(model, "embed_dim", 0)))
    return encoder


def resolve_device(device: str):
    import torch

    from ...policies.extras import torch_device

    return torch_device(torch, device)


def features_for(dataset, encoder: Encoder, samples: list[dict], progress: bool = True) -> dict[str, np.ndarray]:
    """Every sample's features, extracted where not cached yet; {sample id: (layers, rows, cols, dim) float16}."""
    from tqdm import tqdm

    folder = Path(dataset.folder) / "features" / encoder.key
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "encoder.json").write_text(json.dumps(dict(label=encoder.label, identity=encoder.identity,
                                                         info=encoder.info), indent=1, default=str) + "\n")
    todo = [s for s in samples if not (folder / f"{s['id']}.npy").is_file()]
    chunk = 16
    with tqdm(total=len(todo), desc=f"features {encoder.label}", unit="image", disable=not progress or not todo) as bar:
        for start in range(0, len(todo), chunk):
            part = todo[start:start + chunk]
            loaded = [dict(dataset.load(s), id=s["id"]) for s in part]
            for sample, features in zip(part, encoder.extract(loaded)):
                tmp = folder / f"{sample['id']}.partial.npy"
                small = np.abs(features).max(initial=0.0) < 6e4  # float16 unless a token is too large for it
                np.save(tmp, features.astype(np.float16 if small else np.float32))
                os.replace(tmp, folder / f"{sample['id']}.npy")
            bar.update(len(part))
    return {s["id"]: np.load(folder / f"{s['id']}.npy") for s in samples}
