"""The pretrained encoders OpenVLA started from, and how their tensors correspond to a checkpoint's.

Prismatic builds each encoder with ``timm.create_model(id, pretrained=True, num_classes=0, img_size=224,
act_layer=...)``: timm loads the published weights and resamples them to that construction (DINOv2's 37x37
position embedding of 518-pixel training becomes 16x16). ``load_pretrained`` builds the encoder exactly so, from

- nothing: the timm id the checkpoint's config names (downloaded into, or read from, the Hugging Face cache);
- a timm id (``vit_large_patch14_reg4_dinov2.lvd142m``);
- a weight file (``.safetensors`` / ``.bin`` / ``.pth``): loaded through timm's pretrained path
  (``pretrained_cfg_overlay=dict(file=...)``) into the config's architecture, resampled as a download would be;
- a folder in timm's Hugging Face layout (``config.json`` with ``architecture`` and optionally ``model_args``,
  plus ``model.safetensors`` / ``pytorch_model.bin`` / ``open_clip_pytorch_model.bin``).

Names are matched by structure: the pretrained encoder's ``blocks.0.attn.qkv.weight`` is the checkpoint's
``vision_backbone.featurizer.blocks.0.attn.qkv.weight``, and timm's LayerScale ``ls1.gamma`` is the checkpoint's
``ls1.scale_factor`` (OpenVLA's Hugging Face code renames it, because transformers renames parameters called
``gamma`` when it loads). A tensor on one side only, or of another shape, is an error naming it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .checkpoint import PREFIXES, ROLE_NAMES, EncoderSpec
from .errors import RevlaError, one_line

WEIGHT_FILES = ("model.safetensors", "pytorch_model.bin", "open_clip_pytorch_model.bin", "open_clip_model.safetensors")
WEIGHT_SUFFIXES = (".safetensors", ".bin", ".pth", ".pt")
LAYER_SCALE = (".gamma", ".scale_factor")  # timm's name, OpenVLA's Hugging Face name


@dataclass
class Pretrained:
    """A pretrained encoder's state dict (timm names) and where it came from."""

    role: str
    state: dict[str, Any]
    provenance: dict[str, Any]


def import_timm():
    try:
        import timm
    except Exception as err:  # noqa: BLE001 - ImportError, or a torchvision that fails to import
        raise RevlaError(f"the pretrained encoders need timm (pip install 'ood-bench[openvla]'; "
                         f"{type(err).__name__}: {one_line(err, 160)})") from None
    return timm


def sha256(path: Path, chunk: int = 1 << 24) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def _is_path(text: str) -> bool:
    return Path(text).expanduser().exists() or text.startswith(("/", "./", "../", "~")) or text.endswith(WEIGHT_SUFFIXES)


def load_pretrained(spec: EncoderSpec, source: str | None = None) -> Pretrained:
    """The pretrained encoder for ``spec`` (the checkpoint's construction of one role) from ``source``."""
    model, provenance = load_timm(source, spec.model_id, spec.create_kwargs(),
                                  f"pretrained {ROLE_NAMES[spec.role]} encoder")
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    return Pretrained(spec.role, state, provenance)


def load_timm(source: str | None, default_id: str, kwargs: dict, what: str) -> tuple[Any, dict]:
    """A timm ViT with pretrained weights, built with ``kwargs``: from ``source`` (a timm id, a weight file, a timm
    model folder) or, when it is None, the timm id ``default_id``; and where its weights came from."""
    timm = import_timm()
    files: list[Path] = []
    if source is None or not _is_path(source):
        model_id = source or default_id
        arch = model_id.split(".")[0]
        if arch not in timm.list_models():
            raise RevlaError(f"{what}: {model_id!r} is neither a local path nor a timm model name")
        _check_architecture(timm, arch, kwargs, what)
        try:
            model = timm.create_model(model_id, pretrained=True, **kwargs)
        except Exception as err:  # noqa: BLE001 - no network, no cache: one line with the fix
            raise RevlaError(f"{what}: timm cannot load {model_id!r} ({type(err).__name__}: {one_line(err, 200)}); "
                             f"download it where there is internet, or give a local weight file or timm folder") from None
        files = _cached_hub_files(model.pretrained_cfg)
        kind = "timm"
    else:
        path = Path(source).expanduser()
        if not path.exists():
            raise RevlaError(f"{what}: {source} does not exist")
        overlay = {}
        if path.is_dir():
            arch, extra, weights, overlay = _timm_folder(path, what)
            kwargs = {**kwargs, **extra}
        else:
            arch, weights = default_id.split(".")[0], path
        _check_architecture(timm, arch, kwargs, what)
        try:
            model = timm.create_model(arch, pretrained=True, pretrained_cfg_overlay=dict(overlay, file=str(weights)),
                                      **kwargs)
        except Exception as err:  # noqa: BLE001 - a file of another architecture, a corrupt file
            raise RevlaError(f"{what}: cannot load {weights} into timm's {arch} ({type(err).__name__}: "
                             f"{one_line(err, 200)})") from None
        files, kind, model_id = [weights], "local", arch
    provenance = dict(kind=kind, source=source or default_id, timm_model=model_id, create_kwargs=dict(kwargs),
                      files=[dict(path=str(f), sha256=sha256(f)) for f in files])
    if not files:
        provenance["files_note"] = "timm loaded the weights from a cache this tool cannot locate; no sha256"
    return model, provenance


def _check_architecture(timm, arch: str, kwargs: dict, what: str) -> None:
    """Refuse an encoder that has no ViT patch tokens before any weights are read."""
    import torch

    try:
        try:
            with torch.device("meta"):  # the structure only: no memory, no weights
                probe = timm.create_model(arch, pretrained=False, **kwargs)
        except Exception:  # noqa: BLE001 - timm 0.9's ViT init calls .item(): build it on the CPU
            probe = timm.create_model(arch, pretrained=False, **kwargs)
    except Exception as err:  # noqa: BLE001
        try:  # a CNN takes no img_size: built plainly, it says what it is
            plain = timm.create_model(arch, pretrained=False)
        except Exception:  # noqa: BLE001
            plain = None
        if plain is not None:
            require_patch_tokens(plain, arch)
        raise RevlaError(f"{what}: timm cannot build {arch!r} as the checkpoint does ({type(err).__name__}: "
                         f"{one_line(err, 200)})") from None
    require_patch_tokens(probe, arch)


def require_patch_tokens(model: Any, name: str) -> None:
    """A ViT with ``patch_embed``, ``blocks`` and ``get_intermediate_layers``: what OpenVLA's backbone runs and
    the probe reads; anything else (a CNN, a pooled-only model) is refused."""
    if not all(hasattr(model, a) for a in ("patch_embed", "blocks", "get_intermediate_layers")):
        raise RevlaError(f"encoder {name!r} has no patch tokens ({type(model).__name__} is not a ViT with "
                         f"patch_embed, blocks and get_intermediate_layers)")


def _timm_folder(path: Path, what: str) -> tuple[str, dict, Path, dict]:
    config_path = path / "config.json"
    if not config_path.is_file():
        raise RevlaError(f"{what}: {path} has no config.json (a timm model folder: config.json with "
                         f"'architecture', and model.safetensors or pytorch_model.bin)")
    try:
        config = json.loads(config_path.read_text())
        arch = str(config["architecture"])
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise RevlaError(f"{what}: {config_path} names no architecture ({one_line(err)})") from None
    weights = next((path / n for n in WEIGHT_FILES if (path / n).is_file()), None)
    if weights is None:
        raise RevlaError(f"{what}: {path} holds none of {', '.join(WEIGHT_FILES)}")
    cfg = config.get("pretrained_cfg") or {}
    overlay = {k: tuple(cfg[k]) for k in ("mean", "std") if isinstance(cfg.get(k), (list, tuple))}
    return arch, dict(config.get("model_args") or {}), weights, overlay


def _cached_hub_files(pretrained_cfg: Any) -> list[Path]:
    """The files timm downloaded, found in the Hugging Face cache for their sha256."""
    cfg = dict(pretrained_cfg or {})
    hub_id = cfg.get("hf_hub_id")
    if not hub_id:
        return []
    try:
        from huggingface_hub import try_to_load_from_cache
    except ImportError:
        return []
    names = [cfg.get("hf_hub_filename"), "model.safetensors", "open_clip_model.safetensors", "pytorch_model.bin",
             "open_clip_pytorch_model.bin"]
    for name in [n for n in names if n]:
        found = try_to_load_from_cache(hub_id.split("@")[0], name)
        if isinstance(found, str):
            return [Path(found)]
    return []


# --- matching by structure ----------------------------------------------------------------------------------


def match(role: str, checkpoint_shapes: dict[str, tuple[int, ...]], pretrained_shapes: dict[str, tuple[int, ...]],
          *, where: str = "the checkpoint", encoder: str | None = None) -> dict[str, str]:
    """{checkpoint name (without prefix): pretrained name} covering both sides exactly, or a RevlaError naming the
    first tensor that is on one side only or of another shape (and how many more there are)."""
    prefix = PREFIXES[role]
    encoder = encoder or f"pretrained {ROLE_NAMES[role]} encoder"
    pairs, extra = {}, []
    for name in sorted(pretrained_shapes):
        counterpart = _counterpart(name, checkpoint_shapes)
        if counterpart is None:
            extra.append(name)
        else:
            pairs[counterpart] = name
    missing = sorted(set(checkpoint_shapes) - set(pairs))
    if extra:
        raise RevlaError(f"the {encoder} has a tensor {where} lacks: {extra[0]} (no {prefix}{extra[0]})"
                         + _more(len(extra) + len(missing)))
    if missing:
        raise RevlaError(f"{where} has a tensor the {encoder} lacks: {prefix}{missing[0]}" + _more(len(missing)))
    wrong = [(c, p) for c, p in sorted(pairs.items()) if tuple(checkpoint_shapes[c]) != tuple(pretrained_shapes[p])]
    if wrong:
        c, p = wrong[0]
        raise RevlaError(f"{prefix}{c} is {tuple(checkpoint_shapes[c])} in {where} but {p} is "
                         f"{tuple(pretrained_shapes[p])} in the {encoder}" + _more(len(wrong)))
    return pairs


def _counterpart(name: str, names: dict) -> str | None:
    if name in names:
        return name
    for a, b in (LAYER_SCALE, LAYER_SCALE[::-1]):
        if name.endswith(a) and name[: -len(a)] + b in names:
            return name[: -len(a)] + b
    return None


def _more(n: int) -> str:
    return f" ({n - 1} more mismatch{'es' if n > 2 else ''})" if n > 1 else ""


# --- the checkpoint's own encoders as modules (the probe) ---------------------------------------------------


def build_encoder(spec: EncoderSpec, tensors: dict[str, Any] | None = None) -> Any:
    """The checkpoint's encoder as a plain timm module (timm's ``gamma`` names), its weights ``tensors``
    (checkpoint names without the prefix) loaded strictly, matched by structure."""
    timm = import_timm()
    model = timm.create_model(spec.model_id.split(".")[0], pretrained=False, **spec.create_kwargs())
    require_patch_tokens(model, spec.model_id)
    if tensors is not None:
        own = {k: tuple(v.shape) for k, v in model.state_dict().items()}
        pairs = match(spec.role, {k: tuple(v.shape) for k, v in tensors.items()}, own,
                      encoder=f"timm {spec.model_id} encoder built from the config")
        model.load_state_dict({pairs[c]: t for c, t in tensors.items()}, strict=True)
    return model.eval()
