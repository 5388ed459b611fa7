"""Backbone reversal by model merging (ReVLA, Sec. IV-B), as a checkpoint-to-checkpoint tool.

``merge_checkpoint(source, out, alpha, backbones)`` writes a new OpenVLA-architecture checkpoint whose chosen
encoders are

    theta = (1 - alpha) * theta_OpenVLA + alpha * theta_pretrained

(``backbones="d"``: DINOv2 only, ``"ds"``: DINOv2 and SigLIP), every other tensor (the other encoder, the projector,
the Llama) and every other file (config, processor, tokenizer, remote code) copied unchanged, so the result loads
exactly as the source does (``AutoModelForVision2Seq.from_pretrained(out, trust_remote_code=True)``). The merge is
computed in float32 and stored in each tensor's own dtype; alpha = 0 copies the source tensors and alpha = 1 the
pretrained ones (cast), bit for bit. Before anything is written the pretrained encoders are built and matched to
the checkpoint tensor by tensor (``encoders.match``): a missing or extra tensor or a shape difference is one
error naming it. The result is written into a temporary folder beside ``out`` and renamed into place, with

    revla_merge.json   where it came from: source checkpoint, its files' sha256, the encoders (timm id or file,
                       sha256), alpha, backbones, the tensors merged and how far each encoder moved
    policy.yaml        a ``policies/<name>.yaml`` for it (the OpenVLA adapter's settings of ``policies/openvla.yaml``)
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

from .checkpoint import (
    BACKBONES,
    PREFIXES,
    ROLE_NAMES,
    WEIGHT_INDEXES,
    Checkpoint,
    open_checkpoint,
    read_tensors,
    safetensors_metadata,
    write_tensors,
)
from .encoders import Pretrained, load_pretrained, match, sha256
from .errors import RevlaError

PROVENANCE = "revla_merge.json"
POLICY_FILE = "policy.yaml"
OTHER_WEIGHTS = (".safetensors", ".bin", ".pth", ".pt", ".msgpack", ".h5")
FORMULA = "theta = (1 - alpha) * theta_source + alpha * theta_pretrained (float32, stored in the source dtype)"


@dataclass
class MergeResult:
    folder: Path
    alpha: float
    backbones: str
    merged: dict[str, int]  # role -> tensors merged
    untouched: int
    provenance: dict[str, Any]
    seconds: float = 0.0
    policy_file: Path | None = None
    changes: dict[str, float] = field(default_factory=dict)  # role -> max |theta_out - theta_source|


def check_alpha(alpha: Any) -> float:
    try:
        value = float(alpha)
    except (TypeError, ValueError):
        raise RevlaError(f"alpha must be a number in [0, 1], got {alpha!r}") from None
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise RevlaError(f"alpha must be in [0, 1], got {alpha!r}")
    return value


def check_backbones(backbones: str) -> tuple[str, ...]:
    if backbones not in BACKBONES:
        raise RevlaError(f"unknown backbones {backbones!r}: d (DINOv2, the paper's D variants) or ds (DINOv2 and "
                         f"SigLIP, the DS variants)")
    return BACKBONES[backbones]


def merge_tensor(source: Any, pretrained: Any, alpha: float) -> Any:
    """(1 - alpha) * source + alpha * pretrained in float32, in the source's dtype; 0 and 1 exactly."""
    if alpha == 0.0:
        return source.clone()
    if alpha == 1.0:
        return pretrained.to(source.dtype).clone()
    merged = (1.0 - alpha) * source.float() + alpha * pretrained.float()
    return merged.to(source.dtype)


def prepare_merge(source: str, alpha: Any, backbones: str, pretrained_sources: dict[str, str | None] | None = None,
                  out: Path | None = None, overwrite: bool = False):
    """Everything checked before a file is written: the arguments, the checkpoint, ``out``, the encoders and their
    tensor pairs."""
    alpha = check_alpha(alpha)
    roles = check_backbones(backbones)
    checkpoint = open_checkpoint(source)
    if out is not None:
        if out.exists() and out.resolve() == checkpoint.folder.resolve():
            raise RevlaError(f"--out {out} is the source checkpoint; write the merged one elsewhere")
        _check_out(out, overwrite)
    missing = [r for r in roles if r not in checkpoint.encoders]
    if missing:
        raise RevlaError(f"{source!r} has no {ROLE_NAMES[missing[0]]} encoder to revert (its vision backbone: "
                         f"{', '.join(s.model_id for s in checkpoint.encoders.values())}); use --backbones d")
    pretrained, pairs = {}, {}
    for role in roles:
        pretrained[role] = load_pretrained(checkpoint.encoders[role], (pretrained_sources or {}).get(role))
        shapes = {k: tuple(v.shape) for k, v in pretrained[role].state.items()}
        pairs[role] = match(role, checkpoint.tensors_of(role), shapes, where=f"checkpoint {source!r}")
    return alpha, roles, checkpoint, pretrained, pairs


def merge_checkpoint(source: str, out: str | Path, alpha: Any, backbones: str = "ds", *,
                     pretrained_sources: dict[str, str | None] | None = None, name: str | None = None,
                     overwrite: bool = False, log=None) -> MergeResult:
    """Write ``source`` with its ``backbones`` encoders merged at ``alpha`` to ``out`` (see the module doc)."""
    started = time.perf_counter()
    out = Path(out).expanduser()
    if name is not None and (not name or _slug(name) != name):
        raise RevlaError(f"--name {name!r}: a policy name is lower-case letters, digits, '-' and '_'")
    alpha, roles, checkpoint, pretrained, pairs = prepare_merge(source, alpha, backbones, pretrained_sources, out,
                                                                overwrite)
    name = name or _slug(out.name)
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        result = _write(checkpoint, tmp, alpha, roles, pretrained, pairs, log or (lambda message: None))
        provenance = _provenance(checkpoint, tmp, alpha, backbones, pretrained, result)
        (tmp / PROVENANCE).write_text(json.dumps(provenance, indent=2) + "\n")
        _write_policy(tmp / POLICY_FILE, name, out, alpha, backbones, source)
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return MergeResult(out, alpha, backbones, result["merged"], result["untouched"], provenance,
                       time.perf_counter() - started, out / POLICY_FILE, result["changes"])


def _check_out(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise RevlaError(f"--out {out} is a file; give a folder for the merged checkpoint")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise RevlaError(f"--out {out} is not empty (--overwrite replaces it)")
        if not (out / PROVENANCE).is_file():
            raise RevlaError(f"--out {out} holds no merged checkpoint ({PROVENANCE}); it is not replaced")
    if "." in out.name:  # transformers imports a local checkpoint's code as a module named after its folder
        raise RevlaError(f"--out {out}: the folder's name must not contain '.' (transformers imports the "
                         f"checkpoint's remote code as a module named after the folder), e.g. "
                         f"{out.name.replace('.', '')}")
    if not out.parent.exists():
        raise RevlaError(f"--out {out}: the folder {out.parent} does not exist")


def _write(checkpoint: Checkpoint, tmp: Path, alpha: float, roles, pretrained: dict[str, Pretrained],
           pairs: dict[str, dict[str, str]], log) -> dict:
    tmp.mkdir(parents=True)
    weights = set(checkpoint.weight_files)
    used_index = [n for n in WEIGHT_INDEXES if (checkpoint.folder / n).is_file()][:1]
    skipped = []
    for path in sorted(checkpoint.folder.rglob("*")):
        relative = path.relative_to(checkpoint.folder)
        if path.is_dir() or relative.as_posix() in weights or relative.parts[0].startswith("."):
            continue
        if (path.name.endswith(OTHER_WEIGHTS) or path.name in WEIGHT_INDEXES) and relative.as_posix() not in used_index:
            skipped.append(relative.as_posix())  # weights in another format would load unmerged: left out
            continue
        (tmp / relative).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, tmp / relative)  # a hub snapshot's links become files
    merged = {role: 0 for role in roles}
    changes = {role: 0.0 for role in roles}
    untouched = 0
    for file in checkpoint.weight_files:
        log(f"merging {file}")
        tensors = read_tensors(checkpoint.folder / file)
        for key in list(tensors):
            role = next((r for r in roles if key.startswith(PREFIXES[r])), None)
            if role is None:
                untouched += 1
                continue
            src = tensors[key]
            new = merge_tensor(src, pretrained[role].state[pairs[role][key[len(PREFIXES[role]):]]], alpha)
            changes[role] = max(changes[role], float((new.float() - src.float()).abs().max()) if src.numel() else 0.0)
            tensors[key] = new
            merged[role] += 1
        metadata = safetensors_metadata(checkpoint.folder / file) if file.endswith(".safetensors") else None
        (tmp / file).parent.mkdir(parents=True, exist_ok=True)
        write_tensors(tmp / file, tensors, metadata)
        del tensors
    expected = {role: len(pairs[role]) for role in roles}
    if merged != expected:  # every paired tensor is written exactly once
        raise RevlaError(f"merged {merged} tensors, expected {expected}: the weight files changed while merging")
    return dict(merged=merged, untouched=untouched, changes=changes, skipped=skipped)


def _provenance(checkpoint: Checkpoint, tmp: Path, alpha: float, backbones: str,
                pretrained: dict[str, Pretrained], result: dict) -> dict:
    from importlib.metadata import version as installed_version

    def files_of(folder: Path) -> list[dict]:
        found = sorted(p for p in folder.rglob("*") if p.is_file() and not p.relative_to(folder).parts[0].startswith("."))
        return [dict(name=p.relative_to(folder).as_posix(), sha256=sha256(p)) for p in found]

    return dict(
        tool="ood-bench revla merge", ood_bench_version=installed_version("ood-bench"),
        created=datetime.now().astimezone().isoformat(timespec="seconds"),
        method="ReVLA backbone reversal by model merging (Dey et al. 2024, arXiv 2409.15250, Sec. IV-B)",
        formula=FORMULA, alpha=alpha, backbones=backbones,
        source=dict(checkpoint=checkpoint.source, folder=str(checkpoint.folder.resolve()),
                    weight_files=checkpoint.weight_files, files=files_of(checkpoint.folder)),
        encoders={role: dict(prefix=PREFIXES[role], timm_model=checkpoint.encoders[role].model_id,
                             tensors_merged=result["merged"][role],
                             max_abs_change=result["changes"][role], pretrained=pretrained[role].provenance)
                  for role in pretrained},
        untouched_tensors=result["untouched"],
        not_copied=dict(files=result["skipped"], why="weights in a format the checkpoint's index does not use "
                                                      "(they would load unmerged)") if result["skipped"] else None,
        output=dict(files=files_of(tmp)),
    )


def _write_policy(path: Path, name: str, out: Path, alpha: float, backbones: str, source: str) -> None:
    import yaml

    from ..benchmark import paths

    config = yaml.safe_load(paths.data_file("policies", "openvla.yaml").read_text())  # the package's own
    variant = f"{backbones.upper()}, alpha {alpha:g}"
    config.update(name=name, display_name=f"ReVLA merge ({variant})",
                  description=f"{source} with its {' and '.join(ROLE_NAMES[r] for r in BACKBONES[backbones])} "
                              f"encoder{'s' if backbones == 'ds' else ''} merged towards the pretrained weights at "
                              f"alpha {alpha:g} (ood-bench revla merge)",
                  checkpoint=str(out.resolve()))
    header = (f"# Written by `ood-bench revla merge` ({PROVENANCE} beside it says how the checkpoint was made).\n"
              f"# Copy it to policies/{name}.yaml (or a folder named by $OOD_BENCH_POLICY_DIR) to run the checkpoint.\n")
    path.write_text(header + yaml.safe_dump(config, sort_keys=False, allow_unicode=True))


def _slug(text: str) -> str:
    slug = "".join(c if c.isalnum() or c in "-_" else "-" for c in text.lower()).strip("-")
    return slug or "revla-merged"
