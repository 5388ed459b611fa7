"""Write assets/manifest.json from assets/upstream.yaml, the catalogue and a path-faithful mirror of the upstream repos.

    python scripts/make_asset_manifest.py --mirror ../shared/assets

Run it when the list of needed files changes (a new catalogue object, say); the fetcher reads the committed
manifest. The scene's own files come from ``files`` (``{texture}``: each robot texture of ``scenes/suites.yaml``,
"" for none, else "_<texture>"), every object's from its source's ``objects.files`` (``{model}``).
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import json
from pathlib import Path

from ood_bench.benchmark import catalogue, data, paths, suites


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


def patterns(info: dict) -> list[tuple[str, str]]:
    """(group, pattern) of one repository: its scene files per robot texture, then each catalogue object's."""
    textures = ["" if t == "none" else f"_{t}" for t in suites.robot_textures()]
    out = []
    for group, globs in info.get("files", {}).items():
        for pattern in globs:
            for texture in (textures if "{texture}" in pattern else [""]):
                out.append((group, pattern.format(texture=texture)))
    objects = info.get("objects")
    if objects:
        source = Path(objects["catalogue"]).name
        models = [m.model for m in catalogue.catalogue().values() if m.source == source]
        for pattern in objects["files"]:
            for model in (models if "{model}" in pattern else [None]):
                out.append((objects["group"], pattern.format(model=model) if model else pattern))
    return list(dict.fromkeys(out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mirror", type=Path, required=True)
    args = parser.parse_args()
    spec = data.load_yaml(paths.data_file("assets", "upstream.yaml"))
    files = []
    for repo, info in spec["repositories"].items():
        repo_dir = args.mirror / "github" / repo
        for group, pattern in patterns(info):
            for rel in expand(repo_dir, pattern):
                files.append(dict(group=group, repo=repo, commit=info["commit"], path=rel,
                                  size=(repo_dir / rel).stat().st_size, sha256=sha256(repo_dir / rel)))
    manifest = dict(
        about="Upstream files ood-bench needs: fetched by `ood-bench assets fetch`, verified by sha256.",
        files=files,
    )
    out = paths.data_file("assets", "manifest.json")
    out.write_text(json.dumps(manifest, indent=1) + "\n")
    print(f"wrote {out} ({len(files)} files, {sum(f['size'] for f in files) / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
