"""An OpenVLA-architecture checkpoint on disk: its config's vision backbone, its weight files and their tensors.

OpenVLA's Hugging Face checkpoints (``openvla/openvla-7b``, the ReVLA and OpenVLA-fractal releases) are Prismatic
VLMs: ``config.json`` names the fused ``dinosiglip`` vision backbone (``timm_model_ids``: DINOv2 ViT-L/14 with 4
registers, ``vit_large_patch14_reg4_dinov2.lvd142m``, and SigLIP ViT-SO400M/14, ``vit_so400m_patch14_siglip_224``;
``image_sizes``; ``timm_override_act_layers``), and the weights hold the two encoders under
``vision_backbone.featurizer.`` and ``vision_backbone.fused_featurizer.``, the projector under ``projector.`` and
the Llama under ``language_model.``, in safetensors or PyTorch shards (``*.index.json`` maps each tensor to its
shard). Only the headers are read to check a checkpoint; tensors are read one shard, or one name, at a time.

A config may also carry ``timm_model_args`` (one dict per encoder): keyword arguments for ``timm.create_model``
beyond OpenVLA's. OpenVLA's configs have none; the tiny test checkpoints use it for their tiny ViTs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import RevlaError, one_line

ROLES = ("dino", "siglip")
PREFIXES = {"dino": "vision_backbone.featurizer.", "siglip": "vision_backbone.fused_featurizer."}
ROLE_NAMES = {"dino": "DINOv2", "siglip": "SigLIP"}
BACKBONES = {"d": ("dino",), "ds": ("dino", "siglip")}  # the paper's variants: D reverts DINOv2, DS both
# Prismatic's own table (configuration_prismatic.py), for a config that names only its vision_backbone_id
TIMM_IDS = {
    "dinosiglip-vit-so-224px": ["vit_large_patch14_reg4_dinov2.lvd142m", "vit_so400m_patch14_siglip_224"],
    "dinosiglip-vit-so-384px": ["vit_large_patch14_reg4_dinov2.lvd142m", "vit_so400m_patch14_siglip_384"],
}
IMAGE_SIZES = {"dinosiglip-vit-so-224px": [224, 224], "dinosiglip-vit-so-384px": [384, 384]}
ROLE_MARKERS = {"dino": "dinov2", "siglip": "siglip"}  # what the timm id of each role's encoder contains
WEIGHT_INDEXES = ("model.safetensors.index.json", "pytorch_model.bin.index.json")
WEIGHT_SINGLES = ("model.safetensors", "pytorch_model.bin")
PROCESSOR_FILES = ("preprocessor_config.json", "processor_config.json")


@dataclass(frozen=True)
class EncoderSpec:
    """How the checkpoint's code builds one encoder: ``timm.create_model(model_id, pretrained=False,
    num_classes=0, img_size=image_size, act_layer=act_layer, **model_args)``."""

    role: str
    model_id: str
    image_size: int
    act_layer: str | None
    model_args: dict = field(default_factory=dict)

    @property
    def prefix(self) -> str:
        return PREFIXES[self.role]

    def create_kwargs(self) -> dict[str, Any]:
        return dict(num_classes=0, img_size=self.image_size, act_layer=self.act_layer, **self.model_args)


@dataclass
class Checkpoint:
    """A local OpenVLA-architecture checkpoint folder, its config and its weight files' tensor index."""

    folder: Path
    source: str  # what the user named (a path or a hub id)
    config: dict
    encoders: dict[str, EncoderSpec]
    weight_files: list[str]  # relative to folder
    index: dict[str, tuple[str, tuple[int, ...], str]]  # tensor -> (file, shape, dtype)

    def tensors_of(self, role: str) -> dict[str, tuple[int, ...]]:
        """The encoder's tensors, names without the prefix, and their shapes."""
        prefix = PREFIXES[role]
        return {k[len(prefix):]: shape for k, (_, shape, _) in self.index.items() if k.startswith(prefix)}

    def load(self, names: list[str] | None = None) -> dict[str, Any]:
        """Tensors by name (all of them when ``names`` is None), read file by file."""
        wanted = set(self.index) if names is None else set(names)
        out: dict[str, Any] = {}
        for file in self.weight_files:
            keys = [k for k, (f, _, _) in self.index.items() if f == file and k in wanted]
            if keys:
                out.update(read_tensors(self.folder / file, keys))
        return out


def resolve_folder(checkpoint: str, *, download: str = "all") -> Path:
    """The local folder of a checkpoint: a directory, or a Hugging Face id's snapshot (``download="all"``: every
    file; ``"vision"``: the config, processor and only the weight shards holding the vision backbone)."""
    from ..policies.base import PolicyUnavailable
    from ..policies.checkpoints import hub_snapshot, local_checkpoint, looks_like_path

    path = local_checkpoint(checkpoint)
    if path is not None:
        if not path.is_dir():
            raise RevlaError(f"checkpoint {checkpoint!r} is a file, not a checkpoint folder")
        return path
    if looks_like_path(checkpoint) or checkpoint.count("/") != 1:
        raise RevlaError(f"checkpoint {checkpoint!r}: no such folder (and not a Hugging Face id owner/name)")
    try:
        snapshot = hub_snapshot(checkpoint, label="OpenVLA")
    except PolicyUnavailable as err:
        raise RevlaError(str(err)) from None
    if snapshot is not None and _has_weights(Path(snapshot), VISION if download == "vision" else ""):
        return Path(snapshot)  # cached (a probe's download has only the vision shards: a merge fetches the rest)
    return _download(checkpoint, download)


VISION = "vision_backbone."


def _has_weights(folder: Path, prefix: str = "") -> bool:
    """Whether ``folder`` holds the config and every weight file with tensors under ``prefix``."""
    if not (folder / "config.json").is_file():
        return False
    for name in WEIGHT_INDEXES:
        if (folder / name).is_file():
            try:
                weight_map = json.loads((folder / name).read_text())["weight_map"]
            except (OSError, ValueError, KeyError):
                return False
            return all((folder / f).is_file() for k, f in weight_map.items() if k.startswith(prefix))
    return any((folder / name).is_file() for name in WEIGHT_SINGLES)


def _download(repo_id: str, download: str) -> Path:
    import huggingface_hub

    try:
        if download == "all":
            return Path(huggingface_hub.snapshot_download(repo_id))
        folder = Path(huggingface_hub.snapshot_download(repo_id, allow_patterns=["*.json", "*.py", "*.model", "*.txt"]))
        for name in WEIGHT_INDEXES:
            if (folder / name).is_file():
                weight_map = json.loads((folder / name).read_text())["weight_map"]
                shards = sorted({f for k, f in weight_map.items() if k.startswith(VISION)})
                for shard in shards:
                    huggingface_hub.hf_hub_download(repo_id, shard)
                return Path(huggingface_hub.snapshot_download(repo_id, allow_patterns=["*.json", "*.py", *shards]))
        return Path(huggingface_hub.snapshot_download(repo_id))  # one weight file: all of it
    except Exception as err:  # noqa: BLE001 - network, auth, missing repo: one line
        raise RevlaError(f"cannot download {repo_id!r} from the Hugging Face hub ({type(err).__name__}: "
                         f"{one_line(err)})") from None


def open_checkpoint(checkpoint: str, *, download: str = "all") -> Checkpoint:
    """Read and check an OpenVLA-architecture checkpoint; a RevlaError naming what is wrong otherwise.
    ``download="vision"``: only the weight files holding the vision backbone are needed (and indexed)."""
    folder = resolve_folder(checkpoint, download=download)
    config_path = folder / "config.json"
    not_openvla = f"{checkpoint!r} is not an OpenVLA-architecture checkpoint"
    if not config_path.is_file():
        raise RevlaError(f"{not_openvla}: it has no config.json")
    try:
        config = json.loads(config_path.read_text())
    except (OSError, ValueError) as err:
        raise RevlaError(f"{not_openvla}: config.json is not readable JSON ({one_line(err)})") from None
    if not isinstance(config, dict):
        raise RevlaError(f"{not_openvla}: config.json is not a mapping")
    encoders = encoder_specs(config, not_openvla)
    files = weight_files(folder, not_openvla, VISION if download == "vision" else "")
    index = tensor_index(folder, files)
    for role in encoders:
        if not any(k.startswith(PREFIXES[role]) for k in index):
            raise RevlaError(f"{not_openvla}: its weights have no {PREFIXES[role]}* tensors "
                             f"(the {ROLE_NAMES[role]} encoder its config names)")
    return Checkpoint(folder, checkpoint, config, encoders, files, index)


def encoder_specs(config: dict, not_openvla: str) -> dict[str, EncoderSpec]:
    """The encoders the config's vision backbone builds (Prismatic's fields), by role."""
    backbone = config.get("vision_backbone_id")
    ids = config.get("timm_model_ids") or TIMM_IDS.get(backbone)
    if not ids:
        raise RevlaError(f"{not_openvla}: its config names no timm vision backbone (timm_model_ids / "
                         f"vision_backbone_id{f' {backbone!r}' if backbone else ''})")
    fused = config.get("use_fused_vision_backbone", len(ids) == 2)
    sizes = config.get("image_sizes") or IMAGE_SIZES.get(backbone) or [224] * len(ids)
    acts = config.get("timm_override_act_layers") or [None] * len(ids)
    extra = config.get("timm_model_args") or [{}] * len(ids)
    if not (isinstance(ids, list) and len(ids) in (1, 2) and len(sizes) >= len(ids) and len(acts) >= len(ids)
            and len(extra) >= len(ids) and all(isinstance(e, dict) for e in extra)):
        raise RevlaError(f"{not_openvla}: its vision backbone fields (timm_model_ids, image_sizes, "
                         f"timm_override_act_layers) do not describe one or two encoders")
    roles = ("dino", "siglip") if fused and len(ids) == 2 else ("dino",)
    specs = {}
    for i, role in enumerate(roles):
        if ROLE_MARKERS[role] not in str(ids[i]).lower():
            continue  # e.g. a CLIP or SigLIP-only Prismatic: that role has no encoder to revert
        size = sizes[i]
        size = int(size[-1] if isinstance(size, (list, tuple)) else size)
        specs[role] = EncoderSpec(role, str(ids[i]), size, acts[i], dict(extra[i]))
    if "dino" not in specs:
        raise RevlaError(f"{not_openvla}: its first encoder is {ids[0]!r}, not DINOv2 (OpenVLA's dinosiglip "
                         f"backbone: {TIMM_IDS['dinosiglip-vit-so-224px'][0]})")
    return specs


def weight_files(folder: Path, not_openvla: str, prefix: str = "") -> list[str]:
    """The weight files (all, or those holding tensors under ``prefix``: the probe reads the vision backbone's)."""
    for name in WEIGHT_INDEXES:
        if (folder / name).is_file():
            try:
                weight_map = json.loads((folder / name).read_text())["weight_map"]
            except (OSError, ValueError, KeyError) as err:
                raise RevlaError(f"{not_openvla}: {name} is unreadable ({one_line(err)})") from None
            files = sorted({f for k, f in weight_map.items() if k.startswith(prefix)})
            missing = [f for f in files if not (folder / f).is_file()]
            if missing:
                raise RevlaError(f"checkpoint folder {folder} lacks the weight file {missing[0]} that {name} names")
            return files
    for name in WEIGHT_SINGLES:
        if (folder / name).is_file():
            return [name]
    raise RevlaError(f"{not_openvla}: no weights in {folder} ({' / '.join(WEIGHT_SINGLES)} or a sharded index)")


def tensor_index(folder: Path, files: list[str]) -> dict[str, tuple[str, tuple[int, ...], str]]:
    """Every tensor's file, shape and dtype; safetensors headers only, PyTorch files memory-mapped."""
    index = {}
    for file in files:
        path = folder / file
        try:
            if file.endswith(".safetensors"):
                from safetensors import safe_open

                with safe_open(str(path), framework="pt") as f:
                    for key in f.keys():
                        part = f.get_slice(key)
                        index[key] = (file, tuple(part.get_shape()), str(part.get_dtype()))
            else:
                for key, tensor in _torch_load(path).items():
                    index[key] = (file, tuple(tensor.shape), str(tensor.dtype).removeprefix("torch."))
        except RevlaError:
            raise
        except Exception as err:  # noqa: BLE001 - a corrupt or foreign file: one line
            raise RevlaError(f"cannot read the weight file {path} ({type(err).__name__}: {one_line(err)})") from None
    return index


def _torch_load(path: Path) -> dict[str, Any]:
    import torch

    state = torch.load(str(path), map_location="cpu", weights_only=True, mmap=True)
    if not isinstance(state, dict):
        raise RevlaError(f"{path} holds no state dict")
    return state


def read_tensors(path: Path, keys: list[str] | None = None) -> dict[str, Any]:
    """Tensors of one weight file (all, or ``keys``), on the CPU in their stored dtype."""
    if str(path).endswith(".safetensors"):
        from safetensors import safe_open

        with safe_open(str(path), framework="pt") as f:
            return {k: f.get_tensor(k) for k in (keys if keys is not None else f.keys())}
    state = _torch_load(path)
    return {k: state[k].clone() for k in (keys if keys is not None else state)}


def safetensors_metadata(path: Path) -> dict[str, str] | None:
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as f:
        return f.metadata()


def write_tensors(path: Path, tensors: dict[str, Any], metadata: dict[str, str] | None) -> None:
    """One weight file in the format its name says, as transformers writes it."""
    if str(path).endswith(".safetensors"):
        from safetensors.torch import save_file

        save_file({k: v.contiguous() for k, v in tensors.items()}, str(path), metadata=metadata or {"format": "pt"})
    else:
        import torch

        torch.save(tensors, str(path))
