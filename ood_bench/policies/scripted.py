"""A privileged scripted policy: reads the target's pose from the simulator and grasps and lifts it.

It sends the same 7-D actions a learned policy sends (delta TCP position in the robot-base frame,
axis-angle rotation, gripper), so an episode it solves is solvable through the policy interface. It is the
default policy of ``ood-bench run`` and needs no weights. Pure numpy: it can be served remotely.

Strategy: keep the robot's initial, mostly top-down gripper orientation, turned about its own approach axis
so that the fingers close across the target's narrowest horizontal side; move above the grasp point while
turning, descend (a funnel: the lower the closer), close, and lift slowly. Each step commands the remaining
error to the phase's goal (the controller lags its command, so a constant goal converges without
overshoot). The object's height is watched during the lift: if it stays on the table the gripper opens,
backs up and tries again from the object's new pose, as long as the episode's step budget allows; once it has been
held up for a few steps the policy holds still.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import protocol
from .base import Policy, PolicyError, _jsonable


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


def rot_y(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def horizontal_extents(rotation: np.ndarray, half_extents) -> np.ndarray:
    """Half extents of an oriented box along the base frame's x and y axes."""
    return np.abs(rotation[:2, :]) @ np.asarray(half_extents, dtype=np.float64)


def half_width_along(rotation: np.ndarray, half_extents, angle: float) -> float:
    """Half extent of an oriented box along the horizontal direction at ``angle`` (base frame)."""
    u = np.array([np.cos(angle), np.sin(angle), 0.0])
    return float(np.abs(u @ rotation) @ np.asarray(half_extents, dtype=np.float64))


def wrap_half_turn(angle):
    """Wrap to [-pi/2, pi/2): closing directions are the same modulo pi."""
    return (np.asarray(angle) + np.pi / 2) % np.pi - np.pi / 2


class ScriptedPolicy(Policy):
    """Oracle that needs ``observation["state"]`` (see ``PickEnv.privileged_state``)."""

    name = "scripted"
    needs_image = False  # privileged state only: its episodes run physics only

    def __init__(self, config: dict | None = None):
        """``config``: the tunables of ``policies/scripted.yaml``, their one source (``make_policy("scripted")``)."""
        super().__init__(config)
        try:
            self._read_tunables(self.config)
        except KeyError as err:
            raise PolicyError(f"the scripted policy's config lacks {err.args[0]!r}; build it with "
                              f"make_policy('scripted'), which reads policies/scripted.yaml") from None
        self.episode_steps = protocol.for_policy(self.config).max_episode_steps  # the budget it plans with
        self.reset("")

    def _read_tunables(self, c: dict) -> None:
        self.params = c
        self.hover = float(c["hover_m"])
        self.funnel_gain = float(c["funnel_gain"])
        self.lift = float(c["lift_m"])
        self.lift_speed = float(c["lift_speed_m"])
        self.max_translation = float(c["max_translation_m"])
        self.max_rotation = float(c["max_rotation_rad"])
        self.position_tolerance = float(c["position_tolerance_m"])
        self.rotation_tolerance = float(c["rotation_tolerance_rad"])
        self.close_steps = int(c["close_steps"])
        self.squeeze = bool(c["squeeze_while_lifting"])
        self.grasp_depth = float(c["grasp_depth_m"])
        self.table_clearance = float(c["table_clearance_m"])
        self.palm_clearance = float(c["palm_clearance_m"])
        self.grasp_offset = np.asarray(c["grasp_offset_m"], dtype=np.float64).reshape(2)
        self.tilt_compensation = float(c["tilt_compensation_m"])
        self.object_in_tool = np.asarray(c["object_in_tool_m"], dtype=np.float64).reshape(2)
        self.pitch_base = float(c["pitch_base_rad"])
        self.pitch_max = float(c["pitch_max_rad"])
        self.pitch_x0 = float(c["pitch_x0_m"])
        self.pitch_gain = float(c["pitch_gain"])
        self.yaw_axis = str(c["yaw_axis"])
        self.turn_sign = str(c["turn_sign"])
        self.width_tie = float(c["width_tie_m"])
        self.phase_limits = dict(approach=int(c["approach_steps"]), descend=int(c["descend_steps"]))
        self.lift_check_steps = int(c["lift_check_steps"])
        self.lift_check = float(c["lift_check_m"])
        self.success_height = float(c["success_height_m"])
        self.success_steps = int(c["success_steps"])
        self.retry = bool(c["retry"])
        self.retry_min_steps_left = int(c["retry_min_steps_left"])
        self.release_steps = int(c["release_steps"])
        self.empty_check_steps = int(c["empty_check_steps"])
        self.empty_finger_qpos = float(c["empty_finger_qpos"])
        self.stall_motion = float(c["stall_motion_m"])
        self.stall_hover_drop = float(c["stall_hover_drop_m"])
        self.retry_hover = float(c["retry_hover_m"])
        if self.yaw_axis not in ("tool", "base"):
            raise PolicyError(f"yaw_axis must be 'tool' or 'base', got {self.yaw_axis!r}")
        if self.turn_sign not in ("auto", "+", "-"):
            raise PolicyError(f"turn_sign must be 'auto', '+' or '-', got {self.turn_sign!r}")

    def reset(self, instruction: str) -> None:
        self.instruction = instruction
        self._instruction = instruction
        self.phase = "approach"
        self.phase_steps = 0
        self.steps = 0
        self.attempts = 0
        self.goal_rotation = None
        self.grasp_point = None
        self.lift_goal = None
        self.hold_goal = None
        self.lifted_steps = 0
        self.yaw = 0.0
        self.reference_rotation = None
        self.hover_now = self.hover
        self.descend_stalls = 0
        self._previous = None
        self._last_arm = np.zeros(6)

    def describe(self) -> dict:
        return {**_jsonable(self.params), **super().describe(), "name": self.config.get("name", self.name),
                "adapter": "scripted"}

    # ------------------------------------------------------------------ planning
    def _closing_angle(self, rotation: np.ndarray) -> float:
        """Horizontal angle of the direction the fingers close along (the TCP's y axis)."""
        y = rotation[:, 1]
        return float(np.arctan2(y[1], y[0]))

    def _turned(self, tcp_rotation: np.ndarray, yaw: float) -> np.ndarray:
        if self.yaw_axis == "base":
            return rot_z(yaw) @ tcp_rotation
        return tcp_rotation @ rot_z(yaw)  # about the TCP's own z (approach) axis

    def _plan_grasp(self, state: dict, tcp_rotation: np.ndarray):
        target = np.asarray(state["target_pose_at_base"], dtype=np.float64)
        half = np.asarray(state["target_half_extents"], dtype=np.float64)
        obj_rotation = quat_to_matrix(target[3:7])
        if self.reference_rotation is None:
            self.reference_rotation = tcp_rotation.copy()  # the robot's initial gripper orientation
        # pitch the approach axis forward for far targets: keeps the wrist off its joint limit
        pitch = -float(np.clip(self.pitch_gain * (target[0] - self.pitch_x0), 0.0, 1.0)) * self.pitch_max
        pitch -= self.pitch_base
        tcp_rotation = rot_y(pitch) @ self.reference_rotation
        current = self._closing_angle(tcp_rotation)
        # candidate closing directions, as turns from the current one (modulo pi)
        turns = np.deg2rad(np.arange(-90, 90, 2.5))
        widths = np.array([half_width_along(obj_rotation, half, current + t) for t in turns])
        ok = widths <= widths.min() + self.width_tie
        if ok.all():  # round or square in plan view: no turn
            turn = 0.0
        else:
            cost = np.abs(turns) - 1e-3 * (turns if self.turn_sign != "-" else -turns)  # ties: prefer +
            if self.turn_sign == "auto":
                # a target to the robot's left (base y > 0) is reached more easily turned one way
                pref = -1.0 if target[1] > 0 else 1.0
                cost = np.abs(turns) - 1e-3 * pref * turns
            cost[~ok] = np.inf
            turn = float(turns[np.argmin(cost)])
            if self.turn_sign in ("+", "-") and abs(abs(turn) - np.pi / 2) < 0.2:
                turn = abs(turn) * (1.0 if self.turn_sign == "+" else -1.0)
        self.yaw = self._solve_yaw(tcp_rotation, current, turn)
        self.goal_rotation = self._turned(tcp_rotation, self.yaw)
        self._set_grasp_point(state)

    def _solve_yaw(self, tcp_rotation, current, turn) -> float:
        if self.yaw_axis == "base" or abs(turn) < 1e-9:
            return turn
        # turning about the tilted approach axis: find the yaw whose closing direction lands at current + turn
        yaws = turn + np.deg2rad(np.linspace(-20, 20, 161))
        errs = [abs(wrap_half_turn(self._closing_angle(self._turned(tcp_rotation, y)) - current - turn)) for y in yaws]
        return float(yaws[int(np.argmin(errs))])

    def _set_grasp_point(self, state: dict):
        target = np.asarray(state["target_pose_at_base"], dtype=np.float64)
        half = np.asarray(state["target_half_extents"], dtype=np.float64)
        obj_rotation = quat_to_matrix(target[3:7])
        half_height = float(np.abs(obj_rotation[2, :]) @ half)
        grasp = target[:3].copy()
        # the fingers close a few cm above the TCP along the (tilted) approach axis: shift the TCP so that the
        # point where they meet is above the target's centre, plus a fixed offset in the base frame
        grasp[:2] += self.grasp_offset + self.tilt_compensation * self.goal_rotation[:2, 2]
        # and where the target's centre should be in the gripper's own x (across the fingers) and y (closing) axes
        grasp[:2] -= self.goal_rotation[:2, :2] @ self.object_in_tool
        bottom, top = target[2] - half_height, target[2] + half_height
        z = grasp[2] - self.grasp_depth
        z = max(z, top - self.palm_clearance)
        z = max(z, bottom + self.table_clearance)
        grasp[2] = z
        self.grasp_point = grasp

    # ------------------------------------------------------------------ control
    def _move(self, tcp_pos, tcp_rotation, goal_pos, max_translation=None) -> np.ndarray:
        delta = np.asarray(goal_pos, dtype=np.float64) - tcp_pos
        limit = self.max_translation if max_translation is None else max_translation
        norm = np.linalg.norm(delta)
        if norm > limit:
            delta *= limit / norm
        rot = matrix_to_rotvec(self.goal_rotation @ tcp_rotation.T)
        angle = np.linalg.norm(rot)
        if angle > self.max_rotation:
            rot *= self.max_rotation / angle
        return np.concatenate([delta, rot])

    def _rotation_error(self, tcp_rotation) -> float:
        return float(np.linalg.norm(matrix_to_rotvec(self.goal_rotation @ tcp_rotation.T)))

    def _stalled(self, tcp_pos, tcp_rotation, arm) -> bool:
        """The last command moved nothing although it asked for motion (IK failed, e.g. at a joint limit)."""
        if self._previous is None:
            return False
        moved = np.linalg.norm(tcp_pos - self._previous[0])
        turned = np.linalg.norm(matrix_to_rotvec(tcp_rotation @ self._previous[1].T))
        asked = np.linalg.norm(arm[:3]) > 0.01 or np.linalg.norm(arm[3:6]) > 0.05
        return bool(asked and moved < self.stall_motion and turned < 0.01)

    def act(self, observation: dict) -> np.ndarray:
        state = observation["state"]
        tcp = np.asarray(state["tcp_pose_at_base"], dtype=np.float64)
        tcp_pos, tcp_rotation = tcp[:3], quat_to_matrix(tcp[3:7])
        if observation.get("step") is not None:
            self.steps = int(observation["step"])
        steps_left = self.episode_steps - self.steps
        height = float(np.asarray(state["target_pose"], dtype=np.float64)[2] - float(state["target_height_after_settle"]))
        fingers = np.asarray(state.get("finger_qpos", [0.0, 0.0]), dtype=np.float64).reshape(-1)
        empty = float(np.mean(fingers)) > self.empty_finger_qpos  # closed on nothing
        if self.grasp_point is None:
            self._plan_grasp(state, tcp_rotation)
            self.hover_now = self.hover
        stalled = self._stalled(tcp_pos, tcp_rotation, self._last_arm) if self.phase in ("approach", "descend") else False
        self.phase_steps += 1
        gripper = 0.0
        if self.phase == "approach":
            self._set_grasp_point(state)  # follow the target until the gripper goes down
            if stalled:  # a pose high above a far target can be out of reach: come in lower
                self.hover_now = max(0.0, self.hover_now - self.stall_hover_drop)
            horizontal = np.linalg.norm(self.grasp_point[:2] - tcp_pos[:2])
            goal = self.grasp_point + np.array([0.0, 0.0, min(self.hover_now, self.funnel_gain * horizontal)])
            arm = self._move(tcp_pos, tcp_rotation, goal)
            near = np.linalg.norm(goal - tcp_pos) < max(2 * self.position_tolerance, 0.2 * self.hover_now)
            if (near and self._rotation_error(tcp_rotation) < self.rotation_tolerance) \
                    or self.phase_steps >= self.phase_limits["approach"]:
                self._next("descend")
        elif self.phase == "descend":
            arm = self._move(tcp_pos, tcp_rotation, self.grasp_point)
            if stalled:
                self.descend_stalls += 1
            if np.linalg.norm(self.grasp_point - tcp_pos) < self.position_tolerance \
                    or self.phase_steps >= self.phase_limits["descend"] or self.descend_stalls >= 2:
                self._next("close")
        elif self.phase == "close":
            arm = np.zeros(6)
            gripper = 1.0
            if self.phase_steps >= self.close_steps:
                self._next("lift")
                self.lift_goal = tcp_pos + np.array([0.0, 0.0, self.lift])
        elif self.phase == "lift":
            arm = self._move(tcp_pos, tcp_rotation, self.lift_goal)
            arm[:3] = np.clip(arm[:3], -self.lift_speed, self.lift_speed)
            gripper = 1.0 if self.squeeze else 0.0
            self.lifted_steps = self.lifted_steps + 1 if height > self.success_height else 0
            failed = (self.phase_steps >= self.empty_check_steps and empty) or \
                     (self.phase_steps >= self.lift_check_steps and height < self.lift_check)
            if self.lifted_steps >= self.success_steps:
                self._next("hold")
                self.hold_goal = tcp_pos.copy()
            elif self.retry and failed and steps_left >= self.retry_min_steps_left:
                self._next("release")
        elif self.phase == "release":  # open and back up, then plan again from where the object is now
            arm = self._move(tcp_pos, tcp_rotation, tcp_pos + np.array([0.0, 0.0, 0.02]))
            gripper = -1.0
            if self.phase_steps >= self.release_steps:
                self.attempts += 1
                self._plan_grasp(state, tcp_rotation)
                self.hover_now = self.retry_hover
                self._next("approach")
        else:  # hold
            arm = self._move(tcp_pos, tcp_rotation, self.hold_goal)
            gripper = 1.0 if self.squeeze else 0.0
        self.steps += 1
        self._previous = (tcp_pos.copy(), tcp_rotation.copy())
        self._last_arm = arm.copy()
        return np.concatenate([arm, [gripper]]).astype(np.float64)

    def _next(self, phase: str):
        self.phase = phase
        self.phase_steps = 0
        self.descend_stalls = 0
