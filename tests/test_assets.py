"""Asset manifest, fetching from a mirror with checksums, and the prepare step's pure parts."""

import hashlib
import json

import numpy as np
import pytest

from ood_bench.benchmark import assets, catalogue, paths


def test_manifest_is_complete_and_pinned():
    files = assets.load_manifest()
    assert len(files) > 300
    repos = {f.repo: f.commit for f in files}
    assert repos == {"simpler-env/ManiSkill2_real2sim": "ef7a4d4fdf4b69f2c2154db5b15b9ac8dfe10682",
                     "elpis-lab/YCB_Dataset": "b7d8884aff05a801df77486fbc87ebdc7716b309"}
    paths_ = {f.path for f in files}
    for needed in ("data/real_inpainting/google_coke_can_real_eval_1.png", "data/custom/models/opened_coke_can/collision.obj",
                   "ycb/pear/textured.obj", "ycb/mustard_bottle/texture_map.png", "ycb/tomato_soup_can/textured.mtl"):
        assert needed in paths_
    for texture in ("", "_recolor_tabletop_visual_matching_1", "_recolor_tabletop_visual_matching_2",
                    "_recolor_cabinet_visual_matching_1"):
        assert f"{assets.ROBOT_DESCRIPTION}/google_robot_meta_sim_fix_wheel_fix_fingertip{texture}.urdf" in paths_
    assert all(len(f.sha256) == 64 for f in files)
    assert files[0].url.startswith("https://raw.githubusercontent.com/")


@pytest.fixture
def fake_world(tmp_path, monkeypatch):
    """A two-file manifest, a mirror holding those files and an empty cache."""
    mirror = tmp_path / "mirror"
    data = {"a/b/x.txt": b"hello", "a/b/y.bin": b"\x00\x01\x02"}
    entries = []
    for rel, content in data.items():
        dest = mirror / "github" / "owner/repo" / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_bytes(content)
        entries.append(dict(group="g", repo="owner/repo", commit="c" * 40, path=rel, size=len(content),
                            sha256=hashlib.sha256(content).hexdigest()))
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps({"files": entries}))
    monkeypatch.setattr(assets, "load_manifest", lambda path=manifest: [assets.AssetFile(**e) for e in entries])
    monkeypatch.setenv(paths.ENV_CACHE, str(tmp_path / "cache"))
    return mirror


def test_fetch_copies_from_mirror_and_verifies(fake_world):
    assert assets.verify() == ["missing owner/repo/a/b/x.txt", "missing owner/repo/a/b/y.bin"]
    assert assets.fetch(mirror=fake_world, log=lambda m: None) == 2
    assert assets.verify() == []
    assert assets.fetch(mirror=fake_world, log=lambda m: None) == 0  # already there


def test_corrupt_file_is_refetched_and_corrupt_mirror_refused(fake_world):
    assets.fetch(mirror=fake_world, log=lambda m: None)
    local = paths.raw_dir() / "owner/repo/a/b/x.txt"
    local.write_bytes(b"tampered")
    assert assets.verify() == ["corrupt owner/repo/a/b/x.txt"]
    assert assets.fetch(mirror=fake_world, log=lambda m: None) == 1
    (fake_world / "github/owner/repo/a/b/x.txt").write_bytes(b"bad mirror")
    local.unlink()
    with pytest.raises(assets.AssetError, match="checksum mismatch"):
        assets.fetch(mirror=fake_world, log=lambda m: None)
    assert not local.exists()


def test_missing_asset_message_names_the_fix(tmp_path, monkeypatch):
    monkeypatch.setenv(paths.ENV_CACHE, str(tmp_path))
    with pytest.raises(assets.AssetError) as err:
        assets.raw_file(assets.SIMPLER_REPO, "data/real_inpainting/google_coke_can_real_eval_1.png")
    message = str(err.value)
    assert "\n" not in message and "ood-bench assets fetch" in message
    with pytest.raises(assets.AssetError, match="ood-bench assets"):
        assets.prepared_ycb("pear")


def test_mtl_trailing_space_is_fixed():
    assert assets.fix_mtl("newmtl m\nmap_Kd texture_map.png \n") == "newmtl m\nmap_Kd texture_map.png\n"


def test_vertex_shift_keeps_everything_else():
    text = "mtllib textured.mtl\nv 1.0 2.0 3.0\nvt 0.5 0.5\nf 1/1 1/1 1/1\n"
    out = assets._shift_obj_vertices(text, np.array([1.0, 1.0, 1.0]))
    assert out.splitlines() == ["mtllib textured.mtl", "v 0.0000000 1.0000000 2.0000000", "vt 0.5 0.5", "f 1/1 1/1 1/1"]


def test_hull_fit_rule():
    import trimesh

    box = trimesh.creation.box([0.1, 0.1, 0.1])
    assert assets.hulls_fit(box.bounds, box.volume, [box], 0.002, 0.15)
    small = trimesh.creation.box([0.09, 0.1, 0.1])
    assert not assets.hulls_fit(box.bounds, box.volume, [small], 0.002, 0.15)  # 5 mm short on each side


@pytest.mark.slow
def test_prepared_ycb_objects_are_centred_and_fit():
    import trimesh

    for name in ("pear", "mustard_bottle", "tomato_soup_can"):
        folder, meta = assets.prepared_ycb(name)
        visual = trimesh.load(folder / "visual.obj", force="mesh", process=False)
        np.testing.assert_allclose(visual.bounds.mean(axis=0), 0.0, atol=1e-6)
        np.testing.assert_allclose((visual.bounds[1] - visual.bounds[0]) / 2, meta["bbox_half_extents_m"], atol=1e-4)
        hulls = [trimesh.load(p) for p in sorted(folder.glob("collision_*.obj"))]
        lo = np.min([h.bounds[0] for h in hulls], axis=0)
        hi = np.max([h.bounds[1] for h in hulls], axis=0)
        np.testing.assert_allclose(lo, visual.bounds[0], atol=0.0025)
        np.testing.assert_allclose(hi, visual.bounds[1], atol=0.0025)
        assert "map_Kd texture_map.png\n" in (folder / "visual.mtl").read_text()
        assert meta["mass_kg"] == catalogue.get(name).mass_kg
