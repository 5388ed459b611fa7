"""``ood-bench assets``: fetch, prepare or check the upstream assets."""

from __future__ import annotations

from pathlib import Path

from ..benchmark import paths
from ..benchmark.errors import UsageError


def add_parser(sub) -> None:
    p = sub.add_parser("assets", help="fetch, prepare or check the upstream assets")
    p.add_argument("action", choices=["fetch", "prepare", "status"])
    p.add_argument("--mirror", help=f"copy from this local mirror instead of downloading (or ${paths.ENV_MIRROR})")
    p.set_defaults(func=main)


def main(args) -> int:
    from ..benchmark import assets

    if args.action == "fetch":
        assets.fetch(mirror=Path(args.mirror) if args.mirror else None)
    elif args.action == "prepare":
        assets.prepare()
    else:
        info = assets.status()
        print(f"cache: {info['cache']}")
        print(f"raw files: {info['files'] - len(info['problems'])}/{info['files']} present and verified")
        for line in info["problems"][:10]:
            print(f"  {line}")
        print(f"prepared YCB objects: {len(info['prepared_ycb'])}")
        if info["problems"]:
            raise UsageError(f"{len(info['problems'])} asset file(s) missing or corrupt; run: {assets.FIX_COMMAND}")
    return 0
