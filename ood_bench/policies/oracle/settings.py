"""The scripted oracle's tunables as a typed, validated dataclass: their values are stated once, in
``policies/scripted.yaml`` (what each one does is said there), and ``--set KEY=VALUE`` overrides them."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..settings import check_choice, set_frozen

_FLOATS = ("hover_m", "funnel_gain", "lift_m", "lift_speed_m", "max_translation_m", "max_rotation_rad",
           "position_tolerance_m", "rotation_tolerance_rad", "grasp_depth_m", "table_clearance_m", "palm_clearance_m",
           "tilt_compensation_m", "pitch_base_rad", "pitch_max_rad", "pitch_x0_m", "pitch_gain", "width_tie_m",
           "max_grasp_width_m", "width_cost_per_m", "turn_step_deg", "shift_cost_per_m", "pass_margin_m",
           "pass_height_m", "lift_check_m", "success_height_m", "empty_finger_qpos", "stall_motion_m",
           "stall_hover_drop_m", "retry_hover_m")
_INTS = ("close_steps", "approach_steps", "descend_steps", "lift_check_steps", "empty_check_steps", "success_steps",
         "retry_min_steps_left", "release_steps")
_PAIRS = ("grasp_offset_m", "object_in_tool_m")  # (x, y)
_LISTS = ("grasp_clearance_m", "avoid_pitch_rad", "avoid_shift_m")  # one value or a list, tried in turn


@dataclasses.dataclass(frozen=True, kw_only=True)
class OracleSettings:
    # approach, descend, close and lift
    hover_m: float
    funnel_gain: float
    lift_m: float
    lift_speed_m: float
    max_translation_m: float
    max_rotation_rad: float
    position_tolerance_m: float
    rotation_tolerance_rad: float
    close_steps: int
    squeeze_while_lifting: bool
    # where the TCP closes on the target
    grasp_depth_m: float
    table_clearance_m: float
    palm_clearance_m: float
    grasp_offset_m: np.ndarray
    tilt_compensation_m: float
    object_in_tool_m: np.ndarray
    pitch_base_rad: float
    pitch_max_rad: float
    pitch_x0_m: float
    pitch_gain: float
    yaw_axis: str
    turn_sign: str
    width_tie_m: float
    turn_step_deg: float
    # phases, checks and retries
    approach_steps: int
    descend_steps: int
    lift_check_steps: int
    lift_check_m: float
    empty_check_steps: int
    empty_finger_qpos: float
    stall_motion_m: float
    stall_hover_drop_m: float
    success_height_m: float
    success_steps: int
    terminate_after_hold_steps: int | None
    retry: bool
    retry_min_steps_left: int
    release_steps: int
    retry_hover_m: float
    # among distractors
    max_grasp_width_m: float
    width_cost_per_m: float
    grasp_clearance_m: list
    avoid_pitch_rad: list
    avoid_shift_m: list
    shift_cost_per_m: float
    pass_margin_m: float
    pass_height_m: float
    checkpoint: Any = None  # every policy config has one; the oracle loads nothing

    def __post_init__(self) -> None:
        for key in _FLOATS:
            set_frozen(self, key, float(getattr(self, key)))
        for key in _INTS:
            set_frozen(self, key, int(getattr(self, key)))
        for key in _PAIRS:
            set_frozen(self, key, np.asarray(getattr(self, key), dtype=np.float64).reshape(2))
        for key in _LISTS:
            set_frozen(self, key, [float(v) for v in np.ravel(getattr(self, key))])
        for key in ("squeeze_while_lifting", "retry"):
            set_frozen(self, key, bool(getattr(self, key)))
        hold = self.terminate_after_hold_steps
        if hold is not None and int(hold) < 0:
            raise ValueError(f"terminate_after_hold_steps must be >= 0 or null, got {hold!r}")
        set_frozen(self, "terminate_after_hold_steps", None if hold is None else int(hold))
        check_choice("yaw_axis", self.yaw_axis, ("tool", "base"))
        check_choice("turn_sign", self.turn_sign, ("auto", "+", "-"))
