"""The object catalogue: one entry per object an episode can contain, each a YAML file stated once.

``assets/simpler/<id>.yaml`` are SIMPLER's own models (simpler-env/ManiSkill2_real2sim ``data/custom/models/<model>``:
bbox, scale and density from its ``info_pick_custom_v0.json``, collision ``collision.obj``, visual ``textured.dae``),
``assets/ycb/<id>.yaml`` the YCB scans (elpis-lab/YCB_Dataset ``ycb/<id>``, prepared by ``ood-bench assets
prepare``: centred, hulls fitted to the visual mesh, density from ``mass_kg``). An entry states:

    prompt          the object's name in the instruction, "pick <prompt>" (a SIMPLER model's follows SIMPLER's rule)
    kind            fruit | can | bottle | box | mug: a distractor layout's "visually similar" neighbour shares it
    model           SIMPLER's folder (SIMPLER's entries only; a YCB entry's model is its id)
    mass_kg, collision_fit   the YCB scan's mass and how closely its CoACD hulls must fit (YCB entries only)
    rest_quat       the pose it is dropped in (wxyz; default the identity, the scan's canonical resting pose)
    distractor      false keeps it out of the distractor layouts (default true)
    target          {table_ii_column, label}: an OOD target, the Table II column it heads and its header label

From the catalogue follow the asset manifest (``scripts/make_asset_manifest.py``), the OOD suites' targets (those
with ``target``, by column), the prompts, and the layout generator's candidates.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from . import data, paths, protocol
from .episode import IDENTITY_QUAT
from .errors import OodBenchError, lookup

SOURCES = ("simpler", "ycb")  # catalogue folders under assets/


class UnknownObject(OodBenchError, KeyError):
    """No catalogue entry of that id under ``assets/simpler`` or ``assets/ycb``."""


@dataclass(frozen=True)
class TargetColumn:
    """An OOD target's place in Table II: its column (1, 2, ...) and its header label."""

    table_ii_column: int
    label: str


@dataclass(frozen=True)
class ObjectModel:
    id: str
    source: str  # "simpler" | "ycb"
    model: str
    prompt: str
    kind: str
    rest_quat: tuple = IDENTITY_QUAT
    distractor: bool = True  # may be drawn as a distractor by scripts/generate_distractor_layouts.py
    mass_kg: float | None = None  # YCB: the scan's mass
    collision_fit: dict | None = None  # YCB: tol_m, tol_volume
    target: TargetColumn | None = None


def _entry(object_id: str, source: str, spec: dict) -> ObjectModel:
    spec = dict(spec)
    target = spec.pop("target", None)
    return ObjectModel(id=object_id, source=source, model=spec.pop("model", object_id),
                       rest_quat=tuple(float(v) for v in spec.pop("rest_quat", IDENTITY_QUAT)),
                       target=TargetColumn(int(target["table_ii_column"]), str(target["label"])) if target else None,
                       **spec)


@lru_cache(maxsize=1)
def catalogue() -> dict[str, ObjectModel]:
    """Every catalogue entry by id: SIMPLER's models, then the YCB scans, each folder in file-name order."""
    out = {}
    for source in SOURCES:
        for path in sorted(paths.data_file("assets", source).glob("*.yaml")):
            try:
                out[path.stem] = _entry(path.stem, source, data.load_yaml(path))
            except (TypeError, KeyError, ValueError) as err:
                raise OodBenchError(f"{path}: not a catalogue entry ({err})") from None
    return out


def get(object_id: str) -> ObjectModel:
    return lookup(dict(sorted(catalogue().items())), object_id, UnknownObject, "object")


def ood_targets() -> list[str]:
    """The OOD targets, in the order of their Table II columns."""
    targets = [m for m in catalogue().values() if m.target is not None]
    return [m.id for m in sorted(targets, key=lambda m: m.target.table_ii_column)]


def prompt_for(object_id: str) -> str:
    """The language instruction of an episode whose target is ``object_id``, e.g. ``"pick coke can"``."""
    return protocol.instruction(get(object_id).prompt)


def physics() -> dict:
    """Every object's physical material and damping (SIMPLER's): ``scenes/suites.yaml`` ``episode.object_physics``."""
    return dict(data.suites_yaml()["episode"]["object_physics"])
