"""Episode specs: everything that defines one episode, as plain data (no simulator import).

The same spec always gives the same episode: the env drops and settles the objects exactly as SIMPLER does
from these poses, then places the robot, with no randomness left.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

# SIMPLER's coke-can orientations (quaternions wxyz of the dropped can; its long axis is model +y)
COKE_CAN_ORIENTATIONS = {
    "horizontal": (0.0, 0.0, 0.0, 1.0),  # lr_switch: lying left-right, flipped
    "vertical": (0.7071067811865476, 0.0, 0.0, 0.7071067811865476),  # laid_vertically: axis along -x
    "standing": (0.7071067811865476, 0.7071067811865476, 0.0, 0.0),  # upright
}
IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)
SIMPLER_DROP_HEIGHT = 0.5  # objects are dropped from table height + 0.5 m
SIMPLER_XY_RANGE = ((-0.35, -0.12), (-0.02, 0.42))  # x range, y range of SIMPLER's object grid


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
