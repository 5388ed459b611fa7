"""``ood-bench revla``: ReVLA's backbone reversal (docs: ReVLA).

    ood-bench revla merge SOURCE --out DIR --alpha A [--backbones d|ds] [--dino X] [--siglip Y]
    ood-bench revla schedule [--mode gradual|flip] [--total-steps N] [--interval n]

Bad input raises ``RevlaError`` (an ``OodBenchError``): one line and exit status 2, nothing written.
"""

from __future__ import annotations

import sys

from ..revla.errors import RevlaError
from .common import number


def add_parser(sub) -> None:
    revla = sub.add_parser("revla", help="ReVLA's backbone reversal: merge a checkpoint's encoders, print a schedule")
    revla_sub = revla.add_subparsers(dest="revla_command", required=True, parser_class=type(revla))
    p = revla_sub.add_parser("merge", help="write an OpenVLA checkpoint with its encoders merged towards the "
                                           "pretrained ones: (1 - alpha) OpenVLA + alpha pretrained")
    p.add_argument("source", help="OpenVLA-architecture checkpoint: a folder or a Hugging Face id (openvla/openvla-7b)")
    p.add_argument("--out", required=True, help="folder of the merged checkpoint (must not exist or be empty)")
    p.add_argument("--alpha", required=True, type=number, help="merge weight in [0, 1] (1: the pretrained encoders)")
    p.add_argument("--backbones", default="ds", help="d: DINOv2 only (the D variants); ds: DINOv2 and SigLIP "
                                                     "(default; the DS variants)")
    p.add_argument("--dino", help="pretrained DINOv2: a timm id, a weight file or a timm model folder (default: the "
                                  "timm id the checkpoint's config names, vit_large_patch14_reg4_dinov2.lvd142m)")
    p.add_argument("--siglip", help="pretrained SigLIP: as --dino (default: vit_so400m_patch14_siglip_224)")
    p.add_argument("--encoders", help="a folder holding dino/ and siglip/ timm model folders (for both at once)")
    p.add_argument("--name", help="policy name of the written policy.yaml (default: the --out folder's name)")
    p.add_argument("--overwrite", action="store_true", help="replace --out if it holds an earlier merge")
    p.set_defaults(func=merge)

    p = revla_sub.add_parser("schedule", help="print the alphas of a reversal schedule at its step boundaries")
    p.add_argument("--mode", default="gradual", choices=["gradual", "flip"])
    p.add_argument("--total-steps", type=int, default=100_000, help="N (the paper: 100000)")
    p.add_argument("--interval", type=int, default=10_000, help="n: alpha rises by n/N every n steps (the paper: 10000)")
    p.set_defaults(func=schedule)


def merge(args) -> int:
    from pathlib import Path

    from ..revla.merge import merge_checkpoint

    sources = {"dino": args.dino, "siglip": args.siglip}
    if args.encoders:
        folder = Path(args.encoders).expanduser()
        if not folder.is_dir():
            raise RevlaError(f"--encoders {args.encoders}: no such folder")
        for role in sources:
            if sources[role] is None and (folder / role).is_dir():
                sources[role] = str(folder / role)
    result = merge_checkpoint(args.source, args.out, args.alpha, args.backbones, pretrained_sources=sources,
                              name=args.name, overwrite=args.overwrite,
                              log=lambda message: print(message, file=sys.stderr))
    merged = ", ".join(f"{role} {n} tensors (max change {result.changes[role]:.3g})" for role, n in result.merged.items())
    print(f"{result.folder}: alpha {result.alpha:g}, {merged}, {result.untouched} other tensors untouched, "
          f"in {result.seconds:.1f} s; policy config: {result.policy_file}")
    return 0


def schedule(args) -> int:
    from ..revla.schedule import ReversalSchedule

    schedule = ReversalSchedule(args.mode, args.total_steps, args.interval)
    print("step\talpha")
    for step, alpha in schedule.boundaries():
        print(f"{step}\t{alpha:.6g}")
    return 0
