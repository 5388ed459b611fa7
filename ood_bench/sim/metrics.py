"""SIMPLER's success criteria for picking (GraspSingleInSceneEnv.evaluate and GoogleRobot.check_grasp).

Pure logic on contact impulses and heights, so it can be tested on constructed states.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_IMPULSE = 1e-6
MAX_GRASP_ANGLE_DEG = 80.0
CONSECUTIVE_GRASP_STEPS = 5
LIFT_HEIGHT = 0.01
SIGNIFICANT_LIFT_HEIGHT = 0.02
SIGNIFICANT_LIFT_STEPS = 5


def angle_between_deg(a, b) -> float:
    """SIMPLER's compute_angle_between: a zero vector counts as perpendicular (90 degrees)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    a = a / max(np.linalg.norm(a), 1e-6)
    b = b / max(np.linalg.norm(b), 1e-6)
    return float(np.rad2deg(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))))


def finger_side_grasps(impulse_finger, impulse_tip, open_dir_finger, open_dir_tip,
                       min_impulse=MIN_IMPULSE, max_angle_deg=MAX_GRASP_ANGLE_DEG) -> bool:
    """One side of the gripper holds the object: enough impulse on the finger or its tip, pushing it open."""
    strong = max(np.linalg.norm(impulse_finger), np.linalg.norm(impulse_tip)) >= min_impulse
    angle = min(angle_between_deg(open_dir_finger, impulse_finger), angle_between_deg(open_dir_tip, impulse_tip))
    return bool(strong and angle <= max_angle_deg)


def is_grasped(impulses: dict, open_dirs: dict) -> bool:
    """``impulses[side] = (on finger, on tip)``, ``open_dirs[side] = (finger +y, tip +y)`` for side left/right."""
    return all(finger_side_grasps(*impulses[s], *open_dirs[s]) for s in ("left", "right"))


@dataclass
class PickProgress:
    """The per-episode state SIMPLER keeps between steps, and its per-step evaluation."""

    consecutive_grasp_count: int = 0
    lifted: bool = False  # SIMPLER's lifted_obj_falling: sticky while grasped
    n_lift_significant: int = 0
    grasped_ever: bool = False
    consecutive_grasp_ever: bool = False

    def initial_info(self) -> dict:
        """The evaluation of the state before the first step (nothing grasped or lifted yet)."""
        return self._info(grasped=False, consecutive_grasp=False, lifted_significantly=False)

    def _info(self, grasped: bool, consecutive_grasp: bool, lifted_significantly: bool) -> dict:
        return dict(
            is_grasped=bool(grasped),
            consecutive_grasp=bool(consecutive_grasp),
            lifted_object=bool(self.lifted),
            lifted_object_significantly=bool(lifted_significantly),
            success=bool(self.lifted or self.n_lift_significant >= SIGNIFICANT_LIFT_STEPS),
            episode_stats=dict(n_lift_significant=self.n_lift_significant,
                               consec_grasp=self.consecutive_grasp_ever, grasped=self.grasped_ever),
        )

    def update(self, grasped: bool, touching_other: bool, height_above_settle: float) -> dict:
        if grasped:
            self.consecutive_grasp_count += 1
        else:
            self.consecutive_grasp_count = 0
            self.lifted = False
        consecutive_grasp = self.consecutive_grasp_count >= CONSECUTIVE_GRASP_STEPS
        self.lifted = self.lifted or (not touching_other and height_above_settle > LIFT_HEIGHT)
        lifted_significantly = self.lifted and height_above_settle > SIGNIFICANT_LIFT_HEIGHT
        self.n_lift_significant += int(lifted_significantly)
        self.grasped_ever = self.grasped_ever or grasped
        self.consecutive_grasp_ever = self.consecutive_grasp_ever or consecutive_grasp
        return self._info(grasped, consecutive_grasp, lifted_significantly)
