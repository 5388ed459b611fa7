"""A family of deterministic, state-based grasp policies of different quality, run unchanged in SIMPLER's env and here.

Closed-loop agreement (issue 22, item 1) asks whether a policy gets the same outcome in ood-bench's env as in
SIMPLER's own env (ManiSkill2_real2sim on SAPIEN 2.2.2). A learned policy would need SIMPLER's renderer on both
sides; these policies read the state instead, so the comparison measures the physics and the controllers
closed loop: every step each reads the TCP pose (robot-base frame), the object pose (world) and the finger
qpos, and returns SIMPLER's 7-D action for the control mode
``arm_pd_ee_delta_pose_align_interpolate_by_planner_gripper_pd_joint_target_delta_pos_interpolate_by_planner``
(TCP translation in the robot-base frame, axis-angle rotation (always zero here: the start orientation is kept),
gripper: +1 closes by one step of the delta-position target, 0 holds).

The family differs in how well it grasps, so its success rates spread over the range that matters for
ranking policies: the exact grasp at the can's pose, perception offsets along and across the can's axis, a
grasp too high or too low, a short close, a fast lift and a close that starts during the descent. Each is one
:class:`GraspParams`; :class:`GraspPolicy` is the one piece of control code.

This module is numpy only (no ood_bench, no SAPIEN import): SIMPLER's side
(``fidelity/simpler/closed_loop.py``) imports it from SIMPLER's own venv. The state each step is a dict of
numpy arrays / lists (see :data:`STATE_KEYS`); the two adapters (ours in ``fidelity/closed_loop.py``, SIMPLER's
in the harness) build it from each env.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

# what a policy reads each step: TCP pose in the robot-base frame ([x, y, z], [w, x, y, z]); the object's pose in
# the world; the robot base's pose in the world; finger qpos (right, left; rad)
STATE_KEYS = ("tcp_p", "tcp_q", "obj_p", "obj_q", "base_p", "base_q", "fingers")
CAN_AXIS_MODEL = np.array([0.0, 1.0, 0.0])  # the coke can's long axis is its model +y (its bounding box: 0.123 m along y)
EPISODE_STEPS = 80  # SIMPLER's max_episode_steps for the pick-coke-can envs


@dataclass(frozen=True)
class GraspParams:
    """One policy of the family. Offsets in metres; ``along``/``across`` are horizontal, along the can's axis
    projected on the table (the base's x axis where the can stands) and perpendicular to it."""

    name: str
    along: float = 0.0  # perception offset of the grasp point along the can's axis
    across: float = 0.0  # ... across it
    height: float = 0.0  # grasp point above (+) / below (-) the can's centre
    hover: float = 0.08  # the approach ends this far above the grasp point
    close_steps: int = 5  # control steps of +1 gripper action
    lift_per_step: float = 0.015  # commanded z per lift step
    close_early: float = 0.0  # start closing when the TCP is this far above the grasp point (0: at the bottom)
    approach_step: float = 0.04  # largest commanded translation per axis while approaching
    descend_step: float = 0.02  # largest commanded z while descending

    def as_dict(self) -> dict:
        return asdict(self)


EXACT = GraspParams("exact")
FAMILY = (  # in the order they were recorded in SIMPLER's env (docs: fidelity page, closed loop)
    EXACT,
    replace(EXACT, name="across_3.5cm", across=0.035),
    replace(EXACT, name="high_2cm", height=0.02),
    replace(EXACT, name="across_1.5cm", across=0.015),
    replace(EXACT, name="short_close", close_steps=2),
    replace(EXACT, name="along_3.5cm", along=0.035),
    replace(EXACT, name="along_1.5cm", along=0.015),
    replace(EXACT, name="fast_lift", lift_per_step=0.04),
    replace(EXACT, name="low_1.5cm", height=-0.015),
    replace(EXACT, name="early_close", close_early=0.03),
)
BY_NAME = {p.name: p for p in FAMILY}


def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion [w, x, y, z]."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def grasp_point_at_base(state: dict, params: GraspParams) -> np.ndarray:
    """Where the TCP should close, in the robot-base frame: the object's origin, offset as ``params`` says."""
    base_r = quat_to_matrix(state["base_q"])
    axis = quat_to_matrix(state["obj_q"]) @ CAN_AXIS_MODEL
    along = np.array([axis[0], axis[1], 0.0])
    if np.linalg.norm(along) < 0.5:  # standing: "along" is the base's x axis
        along = base_r @ np.array([1.0, 0.0, 0.0])
    along /= np.linalg.norm(along)
    across = np.cross([0.0, 0.0, 1.0], along)
    world = (np.asarray(state["obj_p"], dtype=np.float64) + params.along * along + params.across * across
             + np.array([0.0, 0.0, params.height]))
    return base_r.T @ (world - np.asarray(state["base_p"], dtype=np.float64))


class GraspPolicy:
    """Approach above the grasp point, descend, close, lift; each step commands the remaining error (clipped).

    Phases: ``approach`` (until within 5 mm, at most 35 steps), ``descend`` (until within 4 mm of the grasp
    point's height, at most 20 steps), ``close`` (``close_steps`` steps of +1, no motion), ``lift`` (to the end).
    The grasp point is re-read every step until the close (closed loop), then kept.
    """

    APPROACH_TOL, DESCEND_TOL = 0.005, 0.004
    APPROACH_MAX, DESCEND_MAX = 35, 20

    def __init__(self, params: GraspParams | str = EXACT):
        self.params = BY_NAME[params] if isinstance(params, str) else params
        self.reset()

    def reset(self) -> None:
        self.phase, self.phase_steps, self.closed = "approach", 0, 0

    def _next(self, phase: str) -> None:
        self.phase, self.phase_steps = phase, 0

    def act(self, state: dict) -> np.ndarray:
        """SIMPLER's 7-D action for this step."""
        p = self.params
        tcp = np.asarray(state["tcp_p"], dtype=np.float64)
        goal = grasp_point_at_base(state, p)
        action = np.zeros(7)
        self.phase_steps += 1
        if self.phase == "approach":
            error = goal + np.array([0.0, 0.0, p.hover]) - tcp
            action[:3] = np.clip(error, -p.approach_step, p.approach_step)
            if np.max(np.abs(error)) < self.APPROACH_TOL or self.phase_steps >= self.APPROACH_MAX:
                self._next("descend")
        elif self.phase == "descend":
            error = goal - tcp
            action[:2] = np.clip(error[:2], -p.approach_step, p.approach_step)
            action[2] = np.clip(error[2], -p.descend_step, p.descend_step)
            if p.close_early > 0 and error[2] > -p.close_early and self.closed < p.close_steps:
                action[6] = 1.0
                self.closed += 1
            if abs(error[2]) < self.DESCEND_TOL or self.phase_steps >= self.DESCEND_MAX:
                self._next("close" if self.closed < p.close_steps else "lift")
        elif self.phase == "close":
            action[6] = 1.0
            self.closed += 1
            if self.closed >= p.close_steps:
                self._next("lift")
        else:
            action[2] = p.lift_per_step
        return action


SIGNIFICANT_LIFT_STEPS = 5  # SIMPLER: n_lift_significant >= 5 makes ``success`` true for the rest of the episode


def run_episode(policy: GraspPolicy, reset, step, steps: int = EPISODE_STEPS, stop_when_decided: bool = True) -> dict:
    """Run one episode through an env adapter: ``reset() -> state``, ``step(action) -> (state, info)`` with
    ``info`` holding ``success``, ``is_grasped``, ``grasped_ever`` (bools) and ``n_lift_significant`` after the step.

    Returns the outcome at the last step (as SIMPLER's evaluation takes it), whether the object was ever grasped,
    whether it is grasped at the last step run, the step at which the policy first closed, its phase at the end and
    the steps run. With ``stop_when_decided`` the episode ends once the object has been lifted significantly
    for ``SIGNIFICANT_LIFT_STEPS`` steps: from there SIMPLER's ``success`` is true whatever follows, so the
    label is the one the full 80 steps give (only ``held_at_end`` then refers to that earlier step).
    """
    policy.reset()
    state = reset()
    info, close_step, k = {}, None, 0
    for k in range(1, steps + 1):
        action = policy.act(state)
        if close_step is None and action[6] > 0:
            close_step = k - 1
        state, info = step(action)
        if stop_when_decided and info.get("n_lift_significant", 0) >= SIGNIFICANT_LIFT_STEPS:
            break
    return dict(success=bool(info.get("success", False)), grasped=bool(info.get("grasped_ever", False)),
                held_at_end=bool(info.get("is_grasped", False)), close_step=close_step, phase=policy.phase, steps=k)
