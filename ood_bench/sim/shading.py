"""The overhead camera's shader pack: SAPIEN 3's own ``default`` pack, shading a surface as SIMPLER's renderer does.

SAPIEN 3's ``default`` G-buffer shader turns every surface normal towards the camera (``faceforward``) before
lighting; SAPIEN 2.2.2's, which renders SIMPLER's frames, lights the interpolated normal as it is. The two differ
wherever an interpolated normal points away from the camera, which is along the silhouette of every curved link:
there one renderer lights a pixel and the other leaves it at the ambient grey, one-pixel lines along the arm's
outline (docs/fidelity.md, "The frame the policy sees"). The pack used here is the installed SAPIEN's own shader
files, copied once into the cache with that one statement left out; nothing of SAPIEN's is kept in this package.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import warnings
from functools import lru_cache
from pathlib import Path

from ..benchmark import paths

BASE_PACK = "default"
FRAGMENT_SHADER = "gbuffer.frag"
# the statement of SAPIEN 3's default G-buffer shader that SAPIEN 2.2.2's has not
FACE_FORWARD = "outNormal.xyz = faceforward(outNormal.xyz, inPosition.xyz, outNormal.xyz);"
# what ManiSkill's own "default" shader config sets for its pack (it sets them only for that name)
PICTURE_FORMATS = {"Color": "r32g32b32a32sfloat", "ColorRaw": "r32g32b32a32sfloat",
                   "PositionSegmentation": "r32g32b32a32sfloat"}


def installed_shaders() -> Path:
    """The shader folders of the installed SAPIEN (a pack's shaders include ``../common``)."""
    import sapien

    return Path(sapien.__file__).resolve().parent / "vulkan_shader"


def without_face_forward(source: str) -> str:
    """The fragment shader's text with its turn of the normal towards the camera left out."""
    lines = source.splitlines(keepends=True)
    kept = [line for line in lines if line.strip() != FACE_FORWARD]
    if len(kept) != len(lines) - 1:
        raise ValueError(f"expected one '{FACE_FORWARD}' in the shader, found {len(lines) - len(kept)}")
    return "".join(kept)


def shaders_digest(shaders: Path) -> str:
    """Of every file under the shader folders (names and contents), so that another SAPIEN gets a pack of its own."""
    digest = hashlib.sha256()
    for path in sorted(p for p in shaders.rglob("*") if p.is_file()):
        digest.update(path.relative_to(shaders).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def simpler_shaded_pack(shaders: Path | None = None, cache: Path | None = None) -> Path:
    """The folder of the pack (made once per installed shader source, atomically so that parallel workers agree)."""
    return _pack(shaders or installed_shaders(), cache or paths.cache_dir())


@lru_cache(maxsize=None)  # every env reconfiguration asks again
def _pack(shaders: Path, cache: Path) -> Path:
    source = (shaders / BASE_PACK / FRAGMENT_SHADER).read_text()
    root = cache / "shaders" / f"simpler-shaded-{shaders_digest(shaders)}"
    if not root.is_dir():
        root.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=root.parent, prefix=root.name + "."))
        try:
            shutil.copytree(shaders, staging, dirs_exist_ok=True)
            (staging / BASE_PACK / FRAGMENT_SHADER).write_text(without_face_forward(source))
            os.rename(staging, root)
        except OSError:
            if not root.is_dir():  # another worker made it first otherwise
                raise
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return root / BASE_PACK


def overhead_shader_config():
    """ManiSkill's "default" shader config (its textures and transforms) on the SIMPLER-shaded pack; SAPIEN's own
    pack, with a warning, where the installed shader is not the one this was made for."""
    import sapien
    from mani_skill.render.shaders import PREBUILT_SHADER_CONFIGS, ShaderConfig

    default = PREBUILT_SHADER_CONFIGS[BASE_PACK]
    try:
        pack = simpler_shaded_pack()
    except ValueError as error:
        warnings.warn(f"SAPIEN's default shader as it is ({error}): silhouettes shade unlike SIMPLER's frames")
        return default
    for name, picture_format in PICTURE_FORMATS.items():
        sapien.render.set_picture_format(name, picture_format)
    return ShaderConfig(shader_pack=str(pack), texture_names=dict(default.texture_names),
                        shader_pack_config=dict(default.shader_pack_config),
                        texture_transforms=dict(default.texture_transforms))
