"""Which encoder ``ood-bench probe depth`` reads: a policy's (its checkpoint's), a timm model's, or a control."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import RevlaError, one_line
from .features import Encoder, control_encoder, vit_encoder

DEFAULT_POLICY = "openvla"  # whose image pipeline a plain encoder's images go through


def policy_pipeline(name: str) -> tuple[dict, tuple[int, int]]:
    """A policy config and the (width, height) its adapter resizes to; only OpenVLA-family policies are probed."""
    from ...policies import PolicyError, load_policy_config

    try:
        config = load_policy_config(name)
    except PolicyError as err:
        raise RevlaError(str(err)) from None
    if config.get("adapter") != "openvla":
        raise RevlaError(f"policy {name!r} runs the {config.get('adapter')!r} adapter; the probe reads the vision "
                         f"encoders of OpenVLA-family policies (openvla, openvla-fractal, revla-*)")
    if config.get("resize", "area") != "area":
        raise RevlaError(f"policy {name!r} resizes with {config.get('resize')!r}; the probe follows the OpenVLA "
                         f"adapter's area resize")
    width, height = (int(v) for v in config.get("image_size", (224, 224)))
    return config, (width, height)


def make_encoder(request) -> Encoder:
    """The encoder of a ``ProbeRequest``, built and checked (patch tokens, layer, image size) before any writing."""
    if request.encoder and request.encoder.startswith("control:"):
        _, size = policy_pipeline(DEFAULT_POLICY)
        return control_encoder(request.encoder, request.seed, request.head, size)
    if request.policy:
        return _policy_encoder(request)
    return _timm_encoder(request)


def _policy_encoder(request) -> Encoder:
    from ..checkpoint import PREFIXES, ROLE_NAMES, open_checkpoint
    from ..encoders import build_encoder, sha256

    config, size = policy_pipeline(request.policy)
    source = request.checkpoint or config["checkpoint"]
    checkpoint = open_checkpoint(source, download="vision")
    if request.backbone not in checkpoint.encoders:
        raise RevlaError(f"{source!r} has no {ROLE_NAMES[request.backbone]} encoder (it has "
                         f"{', '.join(checkpoint.encoders)})")
    spec = checkpoint.encoders[request.backbone]
    prefix = PREFIXES[request.backbone]
    tensors = checkpoint.load([k for k in checkpoint.index if k.startswith(prefix)])
    model = build_encoder(spec, {k[len(prefix):]: v for k, v in tensors.items()})
    del tensors
    fused = len(checkpoint.encoders) == 2 or bool(checkpoint.config.get("use_fused_vision_backbone"))
    channels = slice(0, 3) if request.backbone == "dino" else slice(3, 6)
    processor = _image_processor(checkpoint.folder)

    def normalize(images):
        import torch
        from PIL import Image

        pixels = torch.cat([processor(Image.fromarray(image), return_tensors="pt")["pixel_values"] for image in images])
        if fused and pixels.shape[1] != 6:
            raise RevlaError(f"the processor of {source!r} gives {pixels.shape[1]} channels, its fused backbone takes 6")
        return pixels[:, channels if fused else slice(0, 3)].float()

    weights = [dict(file=f, size=(checkpoint.folder / f).stat().st_size) for f in checkpoint.weight_files]
    identity = dict(kind="policy", policy=request.policy, checkpoint=str(Path(checkpoint.folder).resolve()),
                    weights=weights, role=request.backbone, timm_model=spec.model_id,
                    config_sha256=sha256(checkpoint.folder / "config.json"), image_size=list(size))
    label = request.label or f"{request.policy}:{request.backbone}" + (f"@{Path(source).name}" if request.checkpoint else "")
    encoder = vit_encoder(model, label, identity, normalize, request.layer, request.head, size, request.device,
                          request.batch_size)
    encoder.info.update(checkpoint=source, timm_model=spec.model_id, role=request.backbone)
    return encoder


def _image_processor(folder: Path):
    try:
        import transformers

        processor = transformers.AutoProcessor.from_pretrained(str(folder), trust_remote_code=True)
    except Exception as err:  # noqa: BLE001 - the checkpoint's own code failed: one line
        raise RevlaError(f"cannot load the processor of {folder} ({type(err).__name__}: {one_line(err, 200)})") from None
    image_processor = getattr(processor, "image_processor", None)
    if image_processor is None:
        raise RevlaError(f"the processor of {folder} has no image_processor")
    return image_processor


def _timm_encoder(request) -> Encoder:
    from ..encoders import load_timm

    if Path(request.encoder).expanduser().is_file():
        raise RevlaError(f"--encoder {request.encoder} is a file: give a timm id or a timm model folder (config.json "
                         f"naming its architecture, and its weights)")
    _, size = policy_pipeline(DEFAULT_POLICY)
    kwargs = dict(num_classes=0, img_size=size[1])
    model, provenance = load_timm(request.encoder, request.encoder, kwargs, f"encoder {request.encoder!r}")
    cfg = dict(getattr(model, "pretrained_cfg", {}) or {})
    mean = np.asarray(cfg.get("mean", (0.485, 0.456, 0.406)), dtype=np.float32)
    std = np.asarray(cfg.get("std", (0.229, 0.224, 0.225)), dtype=np.float32)

    def normalize(images):
        import torch

        pixels = (np.stack(images).astype(np.float32) / 255.0 - mean) / std
        return torch.from_numpy(pixels).permute(0, 3, 1, 2).contiguous()

    identity = dict(kind="timm", source=provenance["source"], timm_model=provenance["timm_model"],
                    files=provenance["files"], mean=mean.tolist(), std=std.tolist(), image_size=list(size))
    label = request.label or Path(request.encoder).name
    encoder = vit_encoder(model, label, identity, normalize, request.layer, request.head, size, request.device,
                          request.batch_size)
    encoder.info.update(provenance=provenance)
    return encoder
