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
held up for a few steps the policy holds still, and after ``terminate_after_hold_steps`` steps of holding it predicts
termination, as RT-1 does (SimplerEnv's loop ends there and takes ``success`` at that step; ``null``: never, the
episode runs to the horizon).

Among distractors the open gripper must not land on a neighbour (``clearance``: footprints and heights of the
objects and of the gripper's collision shapes, from the privileged state). Every closing direction is scored
by how far the open gripper at its grasp pose stays from the neighbours; the policy takes the smallest turn
across the narrowest side that leaves ``grasp_clearance_m`` (each level in turn), then across a wider side, and
where the usual approach leaves no room also tilts the approach axis (``avoid_pitch_rad``) and shifts the grasp
point across the fingers (``avoid_shift_m``). On the way there the gripper passes ``pass_height_m`` above
anything it would otherwise sweep through, rising first where it is too low (and, where the arm cannot reach
that high, lower by ``stall_hover_drop_m`` at each stall).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...benchmark import protocol
from ...benchmark.rotations import matrix_to_rotvec, quat_to_matrix, rot_y, rot_z, wrap_half_turn
from ..base import Policy, _jsonable
from ..settings import settings_from_config
from . import clearance
from .grasp_options import GraspOptions
from .settings import OracleSettings


class _Now(NamedTuple):
    """What a phase reads of this step: the privileged state and the TCP's pose (robot-base frame)."""

    state: dict
    tcp_pos: np.ndarray
    tcp_rotation: np.ndarray
    stalled: bool  # the last command moved nothing although it asked for motion


class ScriptedPolicy(Policy):
    """Oracle that needs ``observation["state"]`` (see ``PickEnv.privileged_state``)."""

    name = "scripted"
    needs_image = False  # privileged state only: its episodes run physics only

    def __init__(self, config: dict | None = None):
        """``config``: the tunables of ``policies/scripted.yaml``, their one source (``make_policy("scripted")``)."""
        super().__init__(config)
        self.settings = settings_from_config(OracleSettings, self.config)
        # the budget it plans with: the run's horizon (``--max-steps`` reaches the config's protocol)
        self.episode_steps = protocol.resolve(self.config.get("protocol")).max_episode_steps
        self.reset("")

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
        self.terminate = False
        self.yaw = 0.0
        self.reference_rotation = None
        self.grasp_gap = np.inf
        self.grasp_shift = 0.0
        self.pass_relief = 0.0  # how much lower than pass_height_m the arm's reach lets it pass
        self._raised = False
        self.hover_now = self.settings.hover_m
        self.descend_stalls = 0
        self._previous = None
        self._last_arm = np.zeros(6)

    def describe(self) -> dict:
        return {**_jsonable(self.config), **super().describe(), "name": self.config.get("name", self.name),
                "adapter": "scripted"}

    # ------------------------------------------------------------------ planning
    def _closing_angle(self, rotation: np.ndarray) -> float:
        """Horizontal angle of the direction the fingers close along (the TCP's y axis)."""
        y = rotation[:, 1]
        return float(np.arctan2(y[1], y[0]))

    def _turned(self, tcp_rotation: np.ndarray, yaw: float) -> np.ndarray:
        if self.settings.yaw_axis == "base":
            return rot_z(yaw) @ tcp_rotation
        return tcp_rotation @ rot_z(yaw)  # about the TCP's own z (approach) axis

    def _plan_grasp(self, state: dict, tcp_rotation: np.ndarray):
        """Choose the gripper's orientation and the grasp point: close across the target's narrowest side with the
        smallest turn, keeping the open gripper clear of the neighbours; where the robot's usual approach leaves
        no room, also try other tilts of the approach axis and grasp points shifted across the fingers."""
        if self.reference_rotation is None:
            self.reference_rotation = tcp_rotation.copy()  # the robot's initial gripper orientation
        obstacles = clearance.objects_in(state)
        options = self._candidates(state, obstacles, [self.settings.pitch_base_rad], [0.0])
        k = options.choose(self.settings.grasp_clearance_m[:1])
        if k is None:
            more = self._candidates(state, obstacles, self.settings.avoid_pitch_rad, [0.0, *self.settings.avoid_shift_m])
            options = options.extended(more)
            k = options.choose(self.settings.grasp_clearance_m)
        if k is None:  # no way with room: the one that leaves the most
            k = options.roomiest()
        self.yaw = float(options.yaw[k])
        self.grasp_gap = options.gap(k)
        self.grasp_shift = float(options.shift[k])
        self.goal_rotation = options.rotation[k]
        self._set_grasp_point(state)

    def _candidates(self, state: dict, obstacles, pitches, shifts) -> GraspOptions:
        """Every closing direction for each approach tilt and grasp shift, with the target's half width across it
        and a cost (the turn, the change of tilt, the shift); the open gripper's clearance from the neighbours is
        measured when the choice asks for it."""
        target = np.asarray(state["target_pose_at_base"], dtype=np.float64)
        half = np.asarray(state["target_half_extents"], dtype=np.float64)
        obj_rotation = quat_to_matrix(target[3:7])
        hulls = state.get("open_gripper_hulls_at_tcp")
        # the smallest turn; ties: for a target to the robot's left (base y > 0) the one turning the other way
        pref = -1.0 if target[1] > 0 else 1.0
        turns = np.deg2rad(np.arange(-90, 90, self.settings.turn_step_deg))
        out = {key: [] for key in ("yaw", "rotation", "shift", "cost", "width")}
        for pitch_base in pitches:
            # pitch the approach axis forward for far targets: keeps the wrist off its joint limit
            pitch = -float(np.clip(self.settings.pitch_gain * (target[0] - self.settings.pitch_x0_m), 0.0, 1.0)) * self.settings.pitch_max_rad
            pitch -= pitch_base
            tilted = rot_y(pitch) @ self.reference_rotation
            current = self._closing_angle(tilted)
            yaws = self._solve_yaws(tilted, current, turns)
            widths = np.array([self._target_width(state, obj_rotation, half, current + t) for t in turns])
            for shift in shifts:
                for turn, yaw, width in zip(turns, yaws, widths):
                    cost = abs(turn) - 1e-3 * pref * turn + abs(pitch_base - self.settings.pitch_base_rad) \
                        + self.settings.shift_cost_per_m * abs(shift)
                    for key, value in zip(out, (yaw, self._turned(tilted, yaw), shift, cost, width)):
                        out[key].append(value)

        def measure(rotation, shift) -> float:
            if not obstacles or hulls is None:
                return np.inf
            grasp = self._grasp_point(state, rotation, shift)
            return clearance.clearance(clearance.gripper_bodies(grasp, rotation, hulls), obstacles)

        return GraspOptions(**out, measure=measure, max_grasp_width=self.settings.max_grasp_width_m,
                            width_tie=self.settings.width_tie_m, width_cost_per_m=self.settings.width_cost_per_m)

    def _solve_yaws(self, tcp_rotation, current, turns) -> np.ndarray:
        """The yaw that turns the closing direction by each of ``turns`` (modulo pi) from ``current``: of the two
        that do, the smaller, or for a quarter turn the one ``turn_sign`` names."""
        turns = np.asarray(turns, dtype=np.float64)
        if self.settings.yaw_axis == "base":
            return turns
        # turning about the tilted approach axis (which points down: the closing direction turns the other way,
        # and not quite evenly): search a fine grid of yaws for those whose closing direction lands at
        # current + turn, one turning each way
        yaws = np.deg2rad(np.arange(-135.0, 135.0 + 1e-9, 0.25))
        closing = -np.sin(yaws)[:, None] * tcp_rotation[:, 0] + np.cos(yaws)[:, None] * tcp_rotation[:, 1]
        angles = np.arctan2(closing[:, 1], closing[:, 0])
        errors = np.abs(wrap_half_turn(angles[None, :] - current - turns[:, None]))
        positive = np.where(yaws[None, :] >= 0, errors, np.inf)
        negative = np.where(yaws[None, :] <= 0, errors, np.inf)
        up, down = yaws[np.argmin(positive, axis=1)], yaws[np.argmin(negative, axis=1)]
        found_up = np.min(positive, axis=1) < np.deg2rad(1.0)
        found_down = np.min(negative, axis=1) < np.deg2rad(1.0)
        smaller = np.where(found_up & (~found_down | (up < -down)), up, down)
        if self.settings.turn_sign == "auto":
            named = smaller
        else:
            named = np.where(found_up & (self.settings.turn_sign == "+") | ~found_down, up, down)
        quarter = np.abs(np.abs(turns) - np.pi / 2) < 0.2
        return np.where(np.abs(turns) < 1e-9, 0.0, np.where(quarter, named, smaller))

    def _set_grasp_point(self, state: dict):
        self.grasp_point = self._grasp_point(state, self.goal_rotation, self.grasp_shift)

    @staticmethod
    def _target_width(state: dict, obj_rotation, half, angle: float) -> float:
        """The target's half width along the horizontal direction at ``angle``: of its footprint, or its box."""
        if "target_footprint_at_base" in state:
            return clearance.extent_along(state["target_footprint_at_base"], [np.cos(angle), np.sin(angle)])[0]
        u = np.array([np.cos(angle), np.sin(angle), 0.0])  # the target's box, turned
        return float(np.abs(u @ obj_rotation) @ np.asarray(half, dtype=np.float64))

    def _grasp_point(self, state: dict, rotation: np.ndarray, shift: float = 0.0) -> np.ndarray:
        """Where the TCP goes to close on the target with the gripper turned to ``rotation``, ``shift`` along the
        gripper's x axis (across the fingers)."""
        target = np.asarray(state["target_pose_at_base"], dtype=np.float64)
        half = np.asarray(state["target_half_extents"], dtype=np.float64)
        obj_rotation = quat_to_matrix(target[3:7])
        half_height = float(np.abs(obj_rotation[2, :]) @ half)
        grasp = target[:3].copy()
        if "target_footprint_at_base" in state:  # midway between where the fingers meet the target
            closing = rotation[:2, 1] / np.linalg.norm(rotation[:2, 1])
            middle = clearance.extent_along(state["target_footprint_at_base"], closing)[1]
            grasp[:2] += (middle - grasp[:2] @ closing) * closing
        # the fingers close a few cm above the TCP along the (tilted) approach axis: shift the TCP so that the
        # point where they meet is above the target's centre, plus a fixed offset in the base frame
        grasp[:2] += self.settings.grasp_offset_m + self.settings.tilt_compensation_m * rotation[:2, 2]
        # and where the target's centre should be in the gripper's own x (across the fingers) and y (closing) axes
        grasp[:2] -= rotation[:2, :2] @ self.settings.object_in_tool_m
        grasp[:2] += shift * rotation[:2, 0]
        bottom, top = target[2] - half_height, target[2] + half_height
        z = grasp[2] - self.settings.grasp_depth_m
        z = max(z, top - self.settings.palm_clearance_m)
        z = max(z, bottom + self.settings.table_clearance_m)
        grasp[2] = z
        return grasp

    # ------------------------------------------------------------------ control
    def _move(self, tcp_pos, tcp_rotation, goal_pos, max_translation=None) -> np.ndarray:
        delta = np.asarray(goal_pos, dtype=np.float64) - tcp_pos
        limit = self.settings.max_translation_m if max_translation is None else max_translation
        norm = np.linalg.norm(delta)
        if norm > limit:
            delta *= limit / norm
        rot = matrix_to_rotvec(self.goal_rotation @ tcp_rotation.T)
        angle = np.linalg.norm(rot)
        if angle > self.settings.max_rotation_rad:
            rot *= self.settings.max_rotation_rad / angle
        return np.concatenate([delta, rot])

    def _pass_above(self, state: dict, tcp_pos, tcp_rotation, goal) -> np.ndarray:
        """The approach goal, raised (or the way to it shortened) so that the open gripper, turned as now and as at
        the grasp, passes above what lies on the way (``clearance.pass_above``)."""
        hulls = state.get("open_gripper_hulls_at_tcp")
        if hulls is None:
            return goal
        return clearance.pass_above(tcp_pos, goal, (tcp_rotation, self.goal_rotation), hulls,
                                    clearance.objects_in(state, with_target=True), self.grasp_point,
                                    self.goal_rotation, self.settings.pass_margin_m, self.settings.pass_height_m, self.pass_relief)

    def _rotation_error(self, tcp_rotation) -> float:
        return float(np.linalg.norm(matrix_to_rotvec(self.goal_rotation @ tcp_rotation.T)))

    def _stalled(self, tcp_pos, tcp_rotation, arm) -> bool:
        """The last command moved nothing although it asked for motion (IK failed, e.g. at a joint limit)."""
        if self._previous is None:
            return False
        moved = np.linalg.norm(tcp_pos - self._previous[0])
        turned = np.linalg.norm(matrix_to_rotvec(tcp_rotation @ self._previous[1].T))
        asked = np.linalg.norm(arm[:3]) > 0.01 or np.linalg.norm(arm[3:6]) > 0.05
        return bool(asked and moved < self.settings.stall_motion_m and turned < 0.01)

    def act(self, observation: dict) -> np.ndarray:
        state = observation["state"]
        tcp = np.asarray(state["tcp_pose_at_base"], dtype=np.float64)
        tcp_pos, tcp_rotation = tcp[:3], quat_to_matrix(tcp[3:7])
        if observation.get("step") is not None:
            self.steps = int(observation["step"])
        if self.grasp_point is None:
            self._plan_grasp(state, tcp_rotation)
            self.hover_now = self.settings.hover_m
        stalled = self._stalled(tcp_pos, tcp_rotation, self._last_arm) if self.phase in ("approach", "descend") else False
        self.phase_steps += 1
        now = _Now(state, tcp_pos, tcp_rotation, stalled)
        arm, gripper = getattr(self, f"_{self.phase}")(now)
        self.steps += 1
        self._previous = (tcp_pos.copy(), tcp_rotation.copy())
        self._last_arm = arm.copy()
        return np.concatenate([arm, [gripper]]).astype(np.float64)

    # one method per phase: (the arm's 6-D command, the gripper) for this step, and the move to the next phase
    def _approach(self, now: _Now):
        s = self.settings
        self._set_grasp_point(now.state)  # follow the target until the gripper goes down
        if now.stalled:  # a pose high above a far target can be out of reach: come in lower
            if self._raised:  # ... even where that passes lower above what lies on the way
                self.pass_relief += s.stall_hover_drop_m
            else:
                self.hover_now = max(0.0, self.hover_now - s.stall_hover_drop_m)
        horizontal = np.linalg.norm(self.grasp_point[:2] - now.tcp_pos[:2])
        funnel = self.grasp_point + np.array([0.0, 0.0, min(self.hover_now, s.funnel_gain * horizontal)])
        goal = self._pass_above(now.state, now.tcp_pos, now.tcp_rotation, funnel)
        self._raised = bool(goal[2] > funnel[2] + 1e-3)
        arm = self._move(now.tcp_pos, now.tcp_rotation, goal)
        near = np.linalg.norm(funnel - now.tcp_pos) < max(2 * s.position_tolerance_m, 0.2 * self.hover_now)
        if (near and self._rotation_error(now.tcp_rotation) < s.rotation_tolerance_rad) \
                or self.phase_steps >= s.approach_steps:
            self._next("descend")
        return arm, 0.0

    def _descend(self, now: _Now):
        s = self.settings
        arm = self._move(now.tcp_pos, now.tcp_rotation, self.grasp_point)
        if now.stalled:
            self.descend_stalls += 1
        if np.linalg.norm(self.grasp_point - now.tcp_pos) < s.position_tolerance_m \
                or self.phase_steps >= s.descend_steps or self.descend_stalls >= 2:
            self._next("close")
        return arm, 0.0

    def _close(self, now: _Now):
        if self.phase_steps >= self.settings.close_steps:
            self._next("lift")
            self.lift_goal = now.tcp_pos + np.array([0.0, 0.0, self.settings.lift_m])
        return np.zeros(6), 1.0

    def _lift(self, now: _Now):
        s = self.settings
        arm = self._move(now.tcp_pos, now.tcp_rotation, self.lift_goal)
        arm[:3] = np.clip(arm[:3], -s.lift_speed_m, s.lift_speed_m)
        state = now.state
        height = float(np.asarray(state["target_pose"], dtype=np.float64)[2] - float(state["target_height_after_settle"]))
        fingers = np.asarray(state.get("finger_qpos", [0.0, 0.0]), dtype=np.float64).reshape(-1)
        empty = float(np.mean(fingers)) > s.empty_finger_qpos  # closed on nothing
        self.lifted_steps = self.lifted_steps + 1 if height > s.success_height_m else 0
        failed = (self.phase_steps >= s.empty_check_steps and empty) or \
                 (self.phase_steps >= s.lift_check_steps and height < s.lift_check_m)
        if self.lifted_steps >= s.success_steps:
            self._next("hold")
            self.hold_goal = now.tcp_pos.copy()
        elif s.retry and failed and self.episode_steps - self.steps >= s.retry_min_steps_left:
            self._next("release")
        return arm, 1.0 if s.squeeze_while_lifting else 0.0

    def _release(self, now: _Now):  # open and back up, then plan again from where the object is now
        arm = self._move(now.tcp_pos, now.tcp_rotation, now.tcp_pos + np.array([0.0, 0.0, 0.02]))
        if self.phase_steps >= self.settings.release_steps:
            self.attempts += 1
            self._plan_grasp(now.state, now.tcp_rotation)
            self.hover_now = self.settings.retry_hover_m
            self.pass_relief = 0.0
            self._next("approach")
        return arm, -1.0

    def _hold(self, now: _Now):
        s = self.settings
        arm = self._move(now.tcp_pos, now.tcp_rotation, self.hold_goal)
        self.terminate = s.terminate_after_hold_steps is not None and self.phase_steps >= s.terminate_after_hold_steps
        return arm, 1.0 if s.squeeze_while_lifting else 0.0

    def should_terminate(self) -> bool:
        """True once the target has been held up for ``terminate_after_hold_steps`` steps."""
        return self.terminate

    def _next(self, phase: str):
        self.phase = phase
        self.phase_steps = 0
        self.descend_stalls = 0
