"""The overhead camera's shader pack: SAPIEN's own default pack without its turn of the normals to the camera."""

from __future__ import annotations

import warnings

import pytest

from ood_bench.sim import shading

FRAGMENT = "void main() {\n  outNormal = vec4(n, 0);\n  " + shading.FACE_FORWARD + "\n}\n"


def _installed_like(root, fragment=FRAGMENT):
    (root / "default").mkdir(parents=True)
    (root / "common").mkdir()
    (root / "default" / "gbuffer.frag").write_text(fragment)
    (root / "default" / "gbuffer.vert").write_text("vertex")
    (root / "common" / "lights.glsl").write_text("lights")  # the packs include ../common
    return root


def test_only_the_face_forward_statement_is_left_out():
    out = shading.without_face_forward(FRAGMENT)
    assert "faceforward" not in out and out == "void main() {\n  outNormal = vec4(n, 0);\n}\n"
    with pytest.raises(ValueError, match="found 0"):
        shading.without_face_forward(out)


def test_the_pack_is_the_installed_shaders_with_that_one_change(tmp_path):
    installed = _installed_like(tmp_path / "installed")
    pack = shading.simpler_shaded_pack(installed, tmp_path / "cache")
    assert (pack / "gbuffer.frag").read_text() == shading.without_face_forward(FRAGMENT)
    assert (pack / "gbuffer.vert").read_text() == "vertex" and (pack.parent / "common" / "lights.glsl").is_file()
    assert (installed / "default" / "gbuffer.frag").read_text() == FRAGMENT  # SAPIEN's own files untouched
    shading._pack.cache_clear()  # as another process would: it finds the folder made before
    (pack / "gbuffer.vert").write_text("kept")
    assert shading.simpler_shaded_pack(installed, tmp_path / "cache") == pack
    assert (pack / "gbuffer.vert").read_text() == "kept"  # made once, not again
    assert [p.name for p in (tmp_path / "cache" / "shaders").iterdir()] == [pack.parent.name]  # no staging left


def test_another_shader_source_gets_a_pack_of_its_own(tmp_path):
    first = shading.simpler_shaded_pack(_installed_like(tmp_path / "a"), tmp_path / "cache")
    second = shading.simpler_shaded_pack(_installed_like(tmp_path / "b", "// v2\n" + FRAGMENT), tmp_path / "cache")
    assert first != second and (second / "gbuffer.frag").read_text().startswith("// v2")
    other = _installed_like(tmp_path / "c")
    (other / "common" / "lights.glsl").write_text("other lights")  # the fragment shader the same, a file it includes not
    third = shading.simpler_shaded_pack(other, tmp_path / "cache")
    assert third not in (first, second) and (third.parent / "common" / "lights.glsl").read_text() == "other lights"


def test_a_shader_without_the_statement_falls_back_to_sapiens_pack_with_a_warning(tmp_path, monkeypatch):
    monkeypatch.setattr(shading, "installed_shaders", lambda: _installed_like(tmp_path / "i", "void main() {}\n"))
    monkeypatch.setenv("OOD_BENCH_CACHE", str(tmp_path / "cache"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        config = shading.overhead_shader_config()
    assert config.shader_pack == "default" and "silhouettes" in str(caught[0].message)


def test_the_overhead_cameras_config_is_the_pack_made_from_the_installed_sapien(tmp_path, monkeypatch):
    monkeypatch.setenv("OOD_BENCH_CACHE", str(tmp_path / "cache"))
    config = shading.overhead_shader_config()
    assert config.shader_pack.endswith("default") and config.shader_pack.startswith(str(tmp_path))
    assert "faceforward" not in (tmp_path / config.shader_pack / "gbuffer.frag").read_text()
    assert set(config.texture_names) >= {"Color", "Position", "Segmentation"}
