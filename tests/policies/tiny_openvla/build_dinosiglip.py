"""Save a tiny OpenVLA-architecture checkpoint with Prismatic's real vision structure, and its "pretrained" encoders.

``python -m tiny_openvla.build_dinosiglip OUT`` (with this folder's parent on the path; torch, transformers and timm)
writes

    OUT/checkpoint/        the model (custom code, ``auto_map``): ``vision_backbone.featurizer`` a tiny timm
                           ``vit_large_patch14_reg4_dinov2``, ``vision_backbone.fused_featurizer`` a tiny timm
                           ``vit_so400m_patch14_siglip_224``, Prismatic's fused projector and the tiny Llama
    OUT/pretrained/dino/   the encoders it "started from", in timm's Hugging Face layout (config.json with
    OUT/pretrained/siglip/ architecture and model_args, model.safetensors), timm's own names (``ls1.gamma``)

The checkpoint's encoders are the pretrained ones moved by seeded noise, as fine-tuning moves them, so merging
them back is measurable. Every tensor is drawn from fixed seeds, whatever timm's or transformers' own initialisation
does: every build is the same model.
"""

import json
import math
import shutil
import sys
from pathlib import Path

import timm
import torch
from safetensors.torch import save_file

from .build import LLAMA_CONFIG, N_BINS, NORM_STATS, auto_model_class_name
from .configuration_tinydinosiglip import TIMM_MODEL_IDS, TinyDinoSigLIPConfig
from .modeling_tinydinosiglip import TinyDinoSigLIPForActionPrediction

HERE = Path(__file__).resolve().parent
# tiny widths and depths of the two timm architectures (embed dims differ, so the roles cannot be confused)
TIMM_MODEL_ARGS = [dict(embed_dim=32, depth=3, num_heads=2), dict(embed_dim=24, depth=3, num_heads=2)]
MEANS = [[0.485, 0.456, 0.406], [0.5, 0.5, 0.5]]  # DINOv2's (ImageNet's) and SigLIP's normalisation
STDS = [[0.229, 0.224, 0.225], [0.5, 0.5, 0.5]]
PRETRAINED_SEED, FINETUNE_SEED, MODEL_SEED = 1, 2, 0
FINETUNE_NOISE = 0.3  # how far "fine-tuning" moved each encoder tensor, relative to its spread
ROLES = ("dino", "siglip")


def tiny_vit(index: int, **extra):
    return timm.create_model(TIMM_MODEL_IDS[index], pretrained=False, **{"num_classes": 0, "img_size": 224,
                                                                          **TIMM_MODEL_ARGS[index], **extra})


def seeded_vit_state(vit, seed: int) -> dict:
    """Every tensor of a timm ViT drawn from ``seed``: a live network (layer scales near 0.5, unit norms)."""
    generator = torch.Generator().manual_seed(seed)
    state = {}
    for name, value in sorted(vit.state_dict().items()):
        noise = torch.randn(value.shape, generator=generator)
        if name.endswith(("gamma", "scale_factor")):
            state[name] = 0.5 + 0.1 * noise
        elif value.dim() == 1 and "norm" in name and name.endswith("weight"):
            state[name] = 1.0 + 0.1 * noise
        elif value.dim() == 1:
            state[name] = 0.02 * noise
        elif name.endswith(("pos_embed", "cls_token", "reg_token", "latent")):
            state[name] = 0.5 * noise
        else:
            state[name] = noise / math.sqrt(max(1, value[0].numel()))
    return state


def finetuned(state: dict, seed: int) -> dict:
    generator = torch.Generator().manual_seed(seed)
    return {k: v + FINETUNE_NOISE * v.std(unbiased=False).clamp_min(1e-3) * torch.randn(v.shape, generator=generator)
            for k, v in sorted(state.items())}


def save_timm_folder(folder: Path, index: int, state: dict, **extra) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    arch = TIMM_MODEL_IDS[index].split(".")[0]
    config = dict(architecture=arch, num_classes=0, model_args={**TIMM_MODEL_ARGS[index], **extra},
                  pretrained_cfg=dict(tag="tiny", mean=MEANS[index], std=STDS[index], input_size=[3, 224, 224]))
    (folder / "config.json").write_text(json.dumps(config, indent=2))
    save_file({k: v.contiguous() for k, v in state.items()}, str(folder / "model.safetensors"))
    return folder


def to_checkpoint_names(state: dict) -> dict:
    """timm's names -> OpenVLA's Hugging Face names (LayerScale ``gamma`` -> ``scale_factor``)."""
    return {(k[: -len("gamma")] + "scale_factor" if k.endswith(".gamma") else k): v for k, v in state.items()}


def build(out: Path, dtype: torch.dtype = torch.float32, max_shard_size: str | None = None) -> dict:
    """The checkpoint (``max_shard_size``: in shards with an index, as OpenVLA's) and its pretrained encoders."""
    out = Path(out)
    folder = out / "checkpoint"
    folder.mkdir(parents=True, exist_ok=True)
    TinyDinoSigLIPConfig.register_for_auto_class()
    TinyDinoSigLIPForActionPrediction.register_for_auto_class(auto_model_class_name())
    config = TinyDinoSigLIPConfig(norm_stats=NORM_STATS, image_size=224, patch_size=14, llama_config=LLAMA_CONFIG,
                                  n_action_bins=N_BINS, pad_to_multiple_of=64, timm_model_ids=TIMM_MODEL_IDS,
                                  image_sizes=[224, 224], timm_override_act_layers=[None, None],
                                  timm_model_args=TIMM_MODEL_ARGS)
    model = TinyDinoSigLIPForActionPrediction(config)
    generator = torch.Generator().manual_seed(MODEL_SEED)
    with torch.no_grad():
        for name, parameter in sorted(model.named_parameters()):
            if name.startswith("vision_backbone."):
                continue  # below: the pretrained encoders, moved
            if parameter.dim() >= 2:
                parameter.copy_(torch.randn(parameter.shape, generator=generator) / math.sqrt(parameter.shape[1]))
            elif name.endswith("bias"):
                parameter.copy_(0.02 * torch.randn(parameter.shape, generator=generator))
            else:  # the Llama's RMSNorm weights
                parameter.fill_(1.0)
        model.projector.fc3.weight.mul_(10.0)  # the image dominates what the model says
        head = model.language_model.get_output_embeddings().weight
        actions = slice(model.vocab_size - N_BINS, model.vocab_size)
        kept = head[actions].clone() * 0.3
        head.zero_()  # it speaks action tokens only
        head[actions] = kept
        paths = {}
        for index, (role, vit) in enumerate(zip(ROLES, (model.vision_backbone.featurizer,
                                                        model.vision_backbone.fused_featurizer))):
            pretrained = seeded_vit_state(tiny_vit(index), PRETRAINED_SEED + 10 * index)
            paths[role] = save_timm_folder(out / "pretrained" / role, index, pretrained)
            vit.load_state_dict(to_checkpoint_names(finetuned(pretrained, FINETUNE_SEED + 10 * index)), strict=True)
    shards = {} if max_shard_size is None else {"max_shard_size": max_shard_size}
    model.to(dtype).save_pretrained(folder, **shards)  # config.json (auto_map), the weights, the code files
    for name in ("processing_tinyvla.py", "processing_tinydinosiglip.py"):
        shutil.copy(HERE / name, folder)
    (folder / "preprocessor_config.json").write_text(json.dumps(dict(
        image_size=224, processor_class="TinyDinoSigLIPProcessor", image_resize_strategy="resize-naive",
        use_fused_vision_backbone=True, input_sizes=[[3, 224, 224], [3, 224, 224]], means=MEANS, stds=STDS,
        interpolations=["bicubic", "bicubic"], auto_map={"AutoProcessor": "processing_tinydinosiglip.TinyDinoSigLIPProcessor"},
    ), indent=2))
    return dict(checkpoint=folder, **paths)


if __name__ == "__main__":
    print(json.dumps({k: str(v) for k, v in build(Path(sys.argv[1])).items()}))
