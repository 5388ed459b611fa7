"""Write assets/manifest.json from assets/groups.yaml and a path-faithful mirror of the upstream repos.

    python scripts/make_asset_manifest.py --mirror ../shared/assets

Run it only when the list of needed files changes; the fetcher reads the committed manifest.
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import json
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def expand(repo_dir: Path, pattern: str) -> list[str]:
    folder, _, leaf = pattern.rpartition("/")
    base = repo_dir / folder
    if not base.is_dir():
        raise SystemExit(f"mirror lacks {base}")
    found = sorted(p.name for p in base.iterdir() if p.is_file() and fnmatch.fnmatch(p.name, leaf))
    if not found:
        raise SystemExit(f"no file matches {pattern} in {repo_dir}")
    return [f"{folder}/{name}" for name in found]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mirror", type=Path, required=True)
    args = parser.parse_args()
    spec = yaml.safe_load((ROOT / "assets" / "groups.yaml").read_text())
    files = []
    for repo, info in spec["repositories"].items():
        repo_dir = args.mirror / "github" / repo
        for group, patterns in info["groups"].items():
            names = info.get("ycb_names", [None]) if any("{name}" in p for p in patterns) else [None]
            for name in names:
                for pattern in patterns:
                    pattern = pattern.format(name=name) if name else pattern
                    for rel in expand(repo_dir, pattern):
                        files.append(
                            dict(group=group, repo=repo, commit=info["commit"], path=rel,
                                 size=(repo_dir / rel).stat().st_size, sha256=sha256(repo_dir / rel))
                        )
    manifest = dict(
        about="Upstream files ood-bench needs: fetched by `ood-bench assets fetch`, verified by sha256.",
        files=files,
    )
    out = ROOT / "assets" / "manifest.json"
    out.write_text(json.dumps(manifest, indent=1) + "\n")
    print(f"wrote {out} ({len(files)} files, {sum(f['size'] for f in files) / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
