"""A privileged scripted policy: reads the target's pose from the simulator and grasps and lifts it.

It sends the same 7-D actions a learned policy sends (delta TCP position in the robot-base frame,
axis-angle rotation, gripper), so an episode it solves is solvable through the policy interface. It is the
default policy of ``ood-bench run`` and needs no weights. Pure numpy: it can be served remotely.

Strategy: keep the robot's initial top-down gripper orientation, turned about the vertical by 0 or 90
degrees so that the fingers close across the target's narrower horizontal side; move above the target,
descend to its centre, close, and lift. Each step commands the remaining error to the phase's goal (the
controller lags its command, so a constant goal converges without overshoot).
"""

from __future__ import annotations

import numpy as np

from .base import Policy

TABLE_CLEARANCE = 0.012  # keep the TCP this far above the table top (base frame z)


def quat_to_matrix(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_rotvec(m: np.ndarray) -> np.ndarray:
    cos = np.clip((np.trace(m) - 1) / 2, -1.0, 1.0)
    angle = np.arccos(cos)
    if angle < 1e-9:
        return np.zeros(3)
    if np.pi - angle < 1e-6:  # 180 degrees: axis from the symmetric part
        axis = np.sqrt(np.maximum((np.diag(m) + 1) / 2, 0))
        axis *= np.sign([1, m[0, 1] + 1e-12, m[0, 2] + 1e-12])
        return axis / np.linalg.norm(axis) * angle
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]]) / (2 * np.sin(angle))
    return axis * angle


def rot_z(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def horizontal_extents(rotation: np.ndarray, half_extents) -> np.ndarray:
    """Half extents of an oriented box along the base frame's x and y axes."""
    return np.abs(rotation[:2, :]) @ np.asarray(half_extents, dtype=np.float64)


class ScriptedPolicy(Policy):
    """Oracle that needs ``observation["state"]`` (see ``PickEnv.privileged_state``)."""

    name = "scripted"

    def __init__(self, config: dict | None = None):
        config = dict(config or {})
        self.config = config
        self.hover = float(config.get("hover_m", 0.10))
        self.lift = float(config.get("lift_m", 0.15))
        self.max_translation = float(config.get("max_translation_m", 0.08))
        self.max_rotation = float(config.get("max_rotation_rad", 0.5))
        self.position_tolerance = float(config.get("position_tolerance_m", 0.01))
        self.close_steps = int(config.get("close_steps", 4))
        self.lift_speed = float(config.get("lift_speed_m", 0.03))  # per step
        self.grasp_depth = float(config.get("grasp_depth_m", 0.02))  # TCP this far below the target's centre
        # where the TCP goes relative to the target's centre, in the gripper's own heading (base frame at yaw 0)
        self.grasp_offset = np.asarray(config.get("grasp_offset_m", [0.0, 0.0]), dtype=np.float64)
        self.phase_limits = dict(approach=int(config.get("approach_steps", 25)), descend=int(config.get("descend_steps", 15)))
        self.reset("")

    def reset(self, instruction: str) -> None:
        self.instruction = instruction
        self.phase = "approach"
        self.phase_steps = 0
        self.start_rotation = None
        self.goal_rotation = None
        self.grasp_point = None

    def describe(self) -> dict:
        return dict(name=self.name, adapter="scripted", **self.config)

    def _plan_grasp(self, state: dict, tcp_rotation: np.ndarray):
        target = np.asarray(state["target_pose_at_base"], dtype=np.float64)
        obj_rotation = quat_to_matrix(target[3:7])
        ext_x, ext_y = horizontal_extents(obj_rotation, state["target_half_extents"])
        # fingers close along the TCP's y axis, which starts along base x: turn 90 degrees if x is the wide side
        yaw = np.pi / 2 if ext_x > ext_y + 1e-3 else 0.0
        self.start_rotation = tcp_rotation
        self.goal_rotation = rot_z(yaw) @ tcp_rotation
        half_height = float(np.abs(obj_rotation[2, :]) @ np.asarray(state["target_half_extents"], dtype=np.float64))
        grasp = target[:3].copy()
        grasp[:2] += rot_z(yaw)[:2, :2] @ self.grasp_offset
        bottom = (target[2] - half_height)
        grasp[2] = max(grasp[2] - self.grasp_depth, bottom + TABLE_CLEARANCE)
        self.grasp_point = grasp

    def _move(self, tcp_pos, tcp_rotation, goal_pos) -> np.ndarray:
        delta = np.asarray(goal_pos) - tcp_pos
        norm = np.linalg.norm(delta)
        if norm > self.max_translation:
            delta *= self.max_translation / norm
        rot = matrix_to_rotvec(self.goal_rotation @ tcp_rotation.T)
        angle = np.linalg.norm(rot)
        if angle > self.max_rotation:
            rot *= self.max_rotation / angle
        return np.concatenate([delta, rot])

    def act(self, observation: dict) -> np.ndarray:
        state = observation["state"]
        tcp = np.asarray(state["tcp_pose_at_base"], dtype=np.float64)
        tcp_pos, tcp_rotation = tcp[:3], quat_to_matrix(tcp[3:7])
        if self.grasp_point is None:
            self._plan_grasp(state, tcp_rotation)
        self.phase_steps += 1
        gripper = 0.0
        if self.phase == "approach":
            goal = self.grasp_point + np.array([0.0, 0.0, self.hover])
            arm = self._move(tcp_pos, tcp_rotation, goal)
            if np.linalg.norm(goal - tcp_pos) < self.position_tolerance * 2 or self.phase_steps >= self.phase_limits["approach"]:
                self._next("descend")
        elif self.phase == "descend":
            arm = self._move(tcp_pos, tcp_rotation, self.grasp_point)
            if np.linalg.norm(self.grasp_point - tcp_pos) < self.position_tolerance or self.phase_steps >= self.phase_limits["descend"]:
                self._next("close")
        elif self.phase == "close":
            arm = np.zeros(6)
            gripper = 1.0
            if self.phase_steps >= self.close_steps:
                self._next("lift")
                self.lift_goal = tcp_pos + np.array([0.0, 0.0, self.lift])
        else:  # lift slowly and hold
            arm = self._move(tcp_pos, tcp_rotation, self.lift_goal)
            arm[:3] = np.clip(arm[:3], -self.lift_speed, self.lift_speed)
        return np.concatenate([arm, [gripper]]).astype(np.float64)

    def _next(self, phase: str):
        self.phase = phase
        self.phase_steps = 0
