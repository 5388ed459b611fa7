"""Episode specs: everything that defines one episode, as plain data (no simulator import).

The same spec always gives the same episode: the env drops and settles the objects exactly as SIMPLER does
from these poses, then places the robot, with no randomness left.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from . import data

_FILE = data.suites_yaml()  # scenes/suites.yaml states these facts; they are read once, here
# SIMPLER's coke-can orientations: the quaternion (wxyz) the can is dropped in, and the flag SIMPLER's env takes
COKE_CAN_ORIENTATIONS = {name: tuple(float(v) for v in o["quat"]) for name, o in _FILE["coke_can_orientations"].items()}
SIMPLER_ORIENTATION_FLAGS = {name: str(o["simpler_flag"]) for name, o in _FILE["coke_can_orientations"].items()}
IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)
SIMPLER_DROP_HEIGHT = float(_FILE["episode"]["drop_height"])  # objects are dropped from table height + this
# x range, y range of SIMPLER's object grid (its episodes draw an xy from them when none is given)
SIMPLER_XY_RANGE = tuple((float(v[0]), float(v[1])) for v in (_FILE["grids"]["simpler_5x5"][k] for k in ("x", "y")))


@dataclass(frozen=True)
class PlacedObject:
    """An object dropped at ``xy`` with orientation ``quat`` (wxyz) from SIMPLER's drop height."""

    object_id: str
    xy: tuple[float, float]
    quat: tuple[float, float, float, float] = IDENTITY_QUAT

    @classmethod
    def from_dict(cls, d: dict) -> "PlacedObject":
        return cls(object_id=d["object_id"], xy=tuple(float(v) for v in d["xy"]),
                   quat=tuple(float(v) for v in d.get("quat", IDENTITY_QUAT)))


@dataclass(frozen=True)
class EpisodeSpec:
    target: PlacedObject
    robot_texture: str = "none"
    orientation: str = ""  # label of the target's orientation ("horizontal", "upright", ...)
    distractors: tuple[PlacedObject, ...] = field(default_factory=tuple)
    seed: int = 0
    episode_id: str = ""

    @property
    def object_ids(self) -> tuple[str, ...]:
        return (self.target.object_id,) + tuple(d.object_id for d in self.distractors)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["distractors"] = [asdict(x) for x in self.distractors]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "EpisodeSpec":
        return cls(
            target=PlacedObject.from_dict(d["target"]),
            robot_texture=d.get("robot_texture", "none") or "none",
            orientation=d.get("orientation", "") or "",
            distractors=tuple(PlacedObject.from_dict(x) for x in d.get("distractors", ())),
            seed=int(d.get("seed", 0)),
            episode_id=d.get("episode_id", ""),
        )


def coke_can_episode(orientation: str, xy, robot_texture: str = "none", **kw) -> EpisodeSpec:
    if orientation not in COKE_CAN_ORIENTATIONS:
        raise ValueError(f"unknown coke-can orientation {orientation!r}; choose one of {', '.join(COKE_CAN_ORIENTATIONS)}")
    return EpisodeSpec(target=PlacedObject("coke_can", tuple(xy), COKE_CAN_ORIENTATIONS[orientation]),
                       robot_texture=robot_texture, orientation=orientation, **kw)
