"""Assets: the manifest of upstream files, fetching them (upstream or a local mirror) and preparing them.

Nothing that comes from upstream is committed. ``assets/manifest.json`` names every file (repository,
commit, path, sha256); ``fetch`` downloads each one from GitHub at that commit, or copies it from a
path-faithful local mirror (``--mirror DIR`` or ``$OOD_BENCH_ASSET_MIRROR``), and verifies its checksum.
``prepare`` turns the raw YCB scans into what the environment loads: meshes centred on their bounding box,
the ``.mtl`` trailing-space quirk fixed, and collision hulls that fit the visual mesh.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import urllib.request
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from . import catalogue, data, paths
from .catalogue import ObjectModel
from .errors import OodBenchError

RAW_URL = "https://raw.githubusercontent.com/{repo}/{commit}/{path}"
FIX_COMMAND = "ood-bench assets fetch && ood-bench assets prepare"
PREPARED_VERSION = 1  # bump when prepare's output changes

SIMPLER_REPO = "simpler-env/ManiSkill2_real2sim"
SIMPLER_MODELS = "data/custom/models"  # a SIMPLER model's folder: collision.obj, textured.dae
SIMPLER_INFO = "data/custom/info_pick_custom_v0.json"  # every SIMPLER model's bbox, scale and density
YCB_REPO = "elpis-lab/YCB_Dataset"
ROBOT_DESCRIPTION = "mani_skill2_real2sim/assets/descriptions/googlerobot_description"


class AssetError(OodBenchError):
    """A needed asset is missing or corrupt; the message is one line naming the command that fixes it."""


@dataclass(frozen=True)
class AssetFile:
    group: str
    repo: str
    commit: str
    path: str
    size: int
    sha256: str

    @property
    def url(self) -> str:
        return RAW_URL.format(repo=self.repo, commit=self.commit, path=self.path)

    def local_path(self, root: Path | None = None) -> Path:
        return (root or paths.raw_dir()) / self.repo / self.path


def manifest_path() -> Path:
    """``assets/manifest.json``: every upstream file (repository, commit, path, size, sha256)."""
    return paths.data_file("assets", "manifest.json")


def load_manifest(path: Path | None = None) -> list[AssetFile]:
    return [AssetFile(**entry) for entry in json.loads((path or manifest_path()).read_text())["files"]]


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def mirror_from_env() -> Path | None:
    value = os.environ.get(paths.ENV_MIRROR)
    return Path(value).expanduser() if value else None


def _copy_atomically(write, dest: Path) -> None:
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=dest.name + ".")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, dest)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def fetch(mirror: Path | None = None, groups: set[str] | None = None, log=print, timeout_s: float = 60.0) -> int:
    """Fetch every manifest file not yet present with the right checksum. Returns the number fetched."""
    mirror = mirror or mirror_from_env()
    fetched = 0
    for entry in load_manifest():
        if groups and entry.group not in groups:
            continue
        dest = entry.local_path()
        if dest.exists() and sha256_of(dest) == entry.sha256:
            continue
        if mirror is not None:
            source = mirror / "github" / entry.repo / entry.path
            if not source.is_file():
                raise AssetError(f"the mirror {mirror} lacks {entry.repo}/{entry.path}")
            _copy_atomically(lambda f, s=source: f.write(s.read_bytes()), dest)
        else:
            try:
                with urllib.request.urlopen(entry.url, timeout=timeout_s) as response:
                    data = response.read()
            except OSError as err:
                raise AssetError(f"could not download {entry.url}: {err}") from None
            _copy_atomically(lambda f, d=data: f.write(d), dest)
        if sha256_of(dest) != entry.sha256:
            dest.unlink()
            raise AssetError(f"checksum mismatch for {entry.repo}/{entry.path} (source {'mirror' if mirror else 'upstream'})")
        fetched += 1
    log(f"assets: {fetched} file(s) fetched into {paths.raw_dir()}")
    return fetched


def verify(groups: set[str] | None = None) -> list[str]:
    """Problems with the raw files (missing or corrupt), one line each; empty when all is well."""
    problems = []
    for entry in load_manifest():
        if groups and entry.group not in groups:
            continue
        dest = entry.local_path()
        if not dest.exists():
            problems.append(f"missing {entry.repo}/{entry.path}")
        elif dest.stat().st_size != entry.size or sha256_of(dest) != entry.sha256:
            problems.append(f"corrupt {entry.repo}/{entry.path}")
    return problems


@lru_cache(maxsize=1)
def object_groups() -> dict[str, str]:
    """A catalogue source (``simpler``, ``ycb``) -> the manifest group of its objects' files (``assets/upstream.yaml``)."""
    repositories = data.load_yaml(paths.data_file("assets", "upstream.yaml"))["repositories"]
    return {Path(r["objects"]["catalogue"]).name: r["objects"]["group"] for r in repositories.values() if "objects" in r}


def check(groups, object_ids) -> None:
    """Raise a one-line AssetError naming the fix unless the raw files of ``groups`` and of the objects are present
    and intact (their checksums, ~0.2 s) and every YCB object is prepared."""
    entries = [catalogue.get(o) for o in sorted(object_ids)]
    wanted = set(groups) | {object_groups()[e.source] for e in entries}
    problems = verify(wanted)
    if problems:
        raise AssetError(f"{len(problems)} asset file(s) missing or corrupt (first: {problems[0]}); run: {FIX_COMMAND}")
    for entry in entries:
        object_files(entry)


def raw_file(repo: str, path: str) -> Path:
    """Path of one raw upstream file; a one-line AssetError names the fix if it is absent."""
    local = paths.raw_dir() / repo / path
    if not local.exists():
        raise AssetError(f"missing asset {repo}/{path} under {paths.raw_dir()}; run: {FIX_COMMAND}")
    return local


# --------------------------------------------------------------------------------------------------
# Prepare: YCB scans -> centred visual mesh + fitted collision hulls + metadata
# --------------------------------------------------------------------------------------------------
def _shift_obj_vertices(text: str, offset: np.ndarray) -> str:
    """Subtract ``offset`` from every ``v x y z`` line, leaving texture coordinates, faces and mtllib as they are."""
    out = []
    for line in text.splitlines():
        if line.startswith("v "):
            parts = line.split()
            xyz = np.array([float(x) for x in parts[1:4]]) - offset
            out.append("v " + " ".join(f"{c:.7f}" for c in xyz) + ("" if len(parts) == 4 else " " + " ".join(parts[4:])))
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def fix_mtl(text: str) -> str:
    """Strip trailing whitespace from every line (YCB's ``map_Kd texture_map.png `` breaks assimp)."""
    return "\n".join(line.rstrip() for line in text.splitlines()) + "\n"


def hulls_fit(visual_bounds: np.ndarray, visual_volume: float, hulls: list, tol_m: float, tol_volume: float) -> bool:
    """Whether convex parts cover the visual mesh: union bbox within ``tol_m`` per face, volume within ``tol_volume``."""
    lo = np.min([h.bounds[0] for h in hulls], axis=0)
    hi = np.max([h.bounds[1] for h in hulls], axis=0)
    bbox_ok = np.all(np.abs(lo - visual_bounds[0]) <= tol_m) and np.all(np.abs(hi - visual_bounds[1]) <= tol_m)
    volume = sum(h.volume for h in hulls)
    return bool(bbox_ok and abs(volume - visual_volume) <= tol_volume * visual_volume)


def prepare_ycb(entry: ObjectModel, out_root: Path | None = None) -> dict:
    """Prepare one YCB object of the catalogue; returns the computed metadata (also written as ``meta.json``)."""
    import trimesh

    name = entry.model
    src = paths.raw_dir() / YCB_REPO / "ycb" / name
    for fname in ("textured.obj", "textured.mtl", "texture_map.png"):
        if not (src / fname).exists():
            raise AssetError(f"missing asset {YCB_REPO}/ycb/{name}/{fname}; run: {FIX_COMMAND}")
    out = (out_root or paths.prepared_dir()) / "ycb" / name
    out.mkdir(parents=True, exist_ok=True)

    visual = trimesh.load(src / "textured.obj", force="mesh", process=False)
    center = visual.bounds.mean(axis=0)
    (out / "visual.obj").write_text(_shift_obj_vertices((src / "textured.obj").read_text(), center).replace(
        "mtllib textured.mtl", "mtllib visual.mtl"))
    (out / "visual.mtl").write_text(fix_mtl((src / "textured.mtl").read_text()))
    shutil.copyfile(src / "texture_map.png", out / "texture_map.png")

    visual_volume = float(abs(visual.volume))  # scans are not quite watertight; close enough to judge a fit
    coacd = [trimesh.load(p) for p in sorted(src.glob("textured_coacd_*.stl"))]
    fit = entry.collision_fit or {}
    use_coacd = bool(coacd) and hulls_fit(visual.bounds, visual_volume, coacd, fit.get("tol_m", 0.002), fit.get("tol_volume", 0.15))
    parts = coacd if use_coacd else [visual.convex_hull]
    for old in out.glob("collision_*.obj"):
        old.unlink()
    for i, part in enumerate(parts):
        part = part.copy()
        part.apply_translation(-center)
        part.export(out / f"collision_{i}.obj")
    collision_volume = float(sum(p.volume for p in parts))
    density = entry.mass_kg / collision_volume
    half = (visual.bounds[1] - visual.bounds[0]) / 2
    result = dict(
        name=name,
        prepared_version=PREPARED_VERSION,
        source_center_m=center.round(6).tolist(),
        bbox_half_extents_m=half.round(5).tolist(),
        collision="coacd" if use_coacd else "visual_convex_hull",
        collision_parts=len(parts),
        collision_volume_m3=collision_volume,
        density_kg_m3=density,
        mass_kg=entry.mass_kg,
    )
    (out / "meta.json").write_text(json.dumps(result, indent=1))
    return result


def ycb_entries() -> list[ObjectModel]:
    return [m for m in catalogue.catalogue().values() if m.source == "ycb"]


def prepare(log=print) -> None:
    """Prepare every YCB object of the catalogue (``assets/ycb``; SIMPLER's models are loaded as published)."""
    problems = verify()
    if problems:
        raise AssetError(f"{len(problems)} raw asset(s) missing or corrupt (first: {problems[0]}); run: ood-bench assets fetch")
    for entry in ycb_entries():
        info = prepare_ycb(entry)
        name = entry.model
        log(f"assets: prepared ycb/{name}: half-extents {info['bbox_half_extents_m']} m, "
            f"{info['collision_parts']} {info['collision']} part(s), density {info['density_kg_m3']:.0f} kg/m3")


def prepared_ycb(name: str) -> tuple[Path, dict]:
    """Folder and metadata of a prepared YCB object; a one-line AssetError names the fix if it is absent."""
    folder = paths.prepared_dir() / "ycb" / name
    meta_path = folder / "meta.json"
    if not meta_path.exists():
        raise AssetError(f"YCB object {name!r} is not prepared under {paths.prepared_dir()}; run: {FIX_COMMAND}")
    meta = json.loads(meta_path.read_text())
    if meta.get("prepared_version") != PREPARED_VERSION:
        raise AssetError(f"YCB object {name!r} was prepared by another version; run: ood-bench assets prepare")
    return folder, meta


def status() -> dict:
    """Counts for ``ood-bench assets status``."""
    manifest = load_manifest()
    problems = verify()
    prepared = [m.model for m in ycb_entries() if (paths.prepared_dir() / "ycb" / m.model / "meta.json").exists()]
    return dict(files=len(manifest), problems=problems, prepared_ycb=prepared, cache=str(paths.cache_dir()))


def object_files(entry: ObjectModel) -> dict:
    """A catalogue object's visual mesh, collision mesh(es), half extents and density, from the asset cache."""
    if entry.source == "simpler":
        folder = raw_file(SIMPLER_REPO, f"{SIMPLER_MODELS}/{entry.model}/collision.obj").parent
        info = _simpler_info()[entry.model]
        lo, hi = np.array(info["bbox"]["min"]), np.array(info["bbox"]["max"])
        return dict(visual=folder / "textured.dae", collisions=[folder / "collision.obj"],
                    half_extents=(hi - lo) / 2 * info["scales"][0], density=float(info["density"]),
                    scale=float(info["scales"][0]))
    folder, meta = prepared_ycb(entry.model)
    return dict(visual=folder / "visual.obj", collisions=sorted(folder.glob("collision_*.obj")),
                half_extents=np.array(meta["bbox_half_extents_m"]), density=float(meta["density_kg_m3"]),
                scale=1.0)


@lru_cache(maxsize=1)
def _simpler_info() -> dict:
    return json.loads(raw_file(SIMPLER_REPO, SIMPLER_INFO).read_text())
