"""SIMPLER's Google-robot controllers, ported to ManiSkill3's controller interface.

SIMPLER drives the static Google robot with ``arm_pd_ee_delta_pose_align_interpolate_by_planner`` and
``gripper_pd_joint_target_delta_pos_interpolate_by_planner`` (simpler-env/ManiSkill2_real2sim,
``agents/configs/google_robot/defaults.py``). ManiSkill3 has neither: its end-effector controller reads the
rotation as XYZ Euler angles, interpolates linearly, and has no ruckig planner, no delta-from-last-drive
target, no target clipping and no small-action rule. The classes here reproduce SIMPLER's semantics:

arm (6-D: dx, dy, dz in the robot-base frame, axis-angle rotation about the TCP in base-aligned axes)
    target TCP pose = (R(rotvec) * sensed_rot, sensed_pos + dpos); pinocchio IK from the sensed qpos
    (on failure the target is the current qpos); a ruckig trajectory from the previous plan's waypoint at
    the end of the last control step (position and velocity; the sensed state on the first step) to the
    IK solution, sampled at 1/sim_freq and followed as drive position targets over the substeps.
gripper (1-D in [-1, 1], +1 closes)
    target = last drive target + 1.31 * a, clipped to the joint limits +/- 0.01; a scaled action below
    1e-3 keeps the previous target; a ruckig trajectory from the sensed position, starting at the
    velocity the previous plan had at the end of the last control step (see ``GripperDeltaTargetPlanner
    Controller``), followed with position and velocity drive targets.

The controllers work on the CPU simulation with one environment (as SIMPLER does) and use numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sapien
from gymnasium import spaces
from mani_skill.agents.controllers.base_controller import BaseController, ControllerConfig
from ruckig import InputParameter, Result, Ruckig, Trajectory

from ..benchmark.rotations import rotvec_to_quat
from .handles import sapien_object


# --------------------------------------------------------------------------------------------------
# Pure helpers
# --------------------------------------------------------------------------------------------------
def ee_align_target(current: sapien.Pose, delta: np.ndarray) -> sapien.Pose:
    """SIMPLER's ``ee_align`` frame: translate in base axes, rotate about the TCP origin in base-aligned axes."""
    delta_pose = sapien.Pose(q=rotvec_to_quat(delta[3:6]))
    target = delta_pose * current
    target.set_p(np.asarray(current.p, dtype=np.float64) + np.asarray(delta[:3], dtype=np.float64))
    return target


def plan_joint_path(start, target, start_vel, vlim, alim, jerklim, dt: float, n_samples: int):
    """Time-optimal jerk-limited path (ruckig) from (start, start_vel, acc 0) to (target, vel 0, acc 0).

    Returns (positions, velocities), each (n_samples + 1, dof), sampled at t = k * dt for k = 0..n_samples,
    holding the final state after the trajectory ends (SIMPLER indexes the path with min(step, len - 1)).
    """
    start = np.asarray(start, dtype=np.float64)
    dof = len(start)
    inp = InputParameter(dof)
    inp.current_position = start
    inp.current_velocity = np.broadcast_to(np.asarray(start_vel, dtype=np.float64), (dof,)).copy()
    inp.current_acceleration = np.zeros(dof)
    inp.target_position = np.asarray(target, dtype=np.float64)
    inp.target_velocity = np.zeros(dof)
    inp.target_acceleration = np.zeros(dof)
    inp.max_velocity = np.full(dof, vlim)
    inp.min_velocity = np.full(dof, -vlim)
    inp.max_acceleration = np.full(dof, alim)
    inp.min_acceleration = np.full(dof, -alim)
    inp.max_jerk = np.full(dof, jerklim)
    trajectory = Trajectory(dof)
    result = Ruckig(dof).calculate(inp, trajectory)
    if result not in (Result.Working, Result.Finished):
        # ruckig could not plan (e.g. an unreachable state): hold the start, as a failed plan does in SIMPLER
        return np.repeat(start[None], n_samples + 1, 0), np.zeros((n_samples + 1, dof))
    duration = trajectory.duration
    positions = np.empty((n_samples + 1, dof))
    velocities = np.empty((n_samples + 1, dof))
    for k in range(n_samples + 1):
        p, v, _ = trajectory.at_time(min(k * dt, duration))
        positions[k], velocities[k] = p, v
    return positions, velocities


def _kinematic_key(articulation) -> tuple:
    """Everything SAPIEN's pinocchio export reads of an articulation (links' inertials, joints' frames, types,
    limits, the tree), as a hashable value."""
    def pose(p):
        return tuple(np.asarray(p.p).tolist() + np.asarray(p.q).tolist())

    links = tuple((link.index, link.mass, tuple(np.asarray(link.inertia).tolist()), pose(link.cmass_local_pose))
                  for link in articulation.links)
    joints = tuple((j.child_link.index, None if j.parent_link is None else j.parent_link.index, j.type,
                    pose(j.pose_in_parent), pose(j.pose_in_child), np.asarray(j.limit).tobytes())
                   for j in articulation.joints)
    return links, joints


_PINOCCHIO_MODELS: dict = {}


def pinocchio_model(articulation):
    """SAPIEN's pinocchio model of ``articulation``, built once per process for each kinematic structure: every
    reset builds a fresh robot of the same URDF, and exporting and parsing it again took a sixth of a reset. The
    model keeps no state between IK calls (each starts from the qpos it is given)."""
    key = _kinematic_key(articulation)
    if key not in _PINOCCHIO_MODELS:
        _PINOCCHIO_MODELS[key] = articulation.create_pinocchio_model()
    return _PINOCCHIO_MODELS[key]


# --------------------------------------------------------------------------------------------------
# Joint-space trajectory follower shared by the arm and the gripper
# --------------------------------------------------------------------------------------------------
class _PlannedJointController(BaseController):
    sets_target_qpos = True
    sets_target_qvel = True
    config: "_PlannedJointConfig"

    def __init__(self, config, articulation, control_freq, sim_freq=None, scene=None):
        super().__init__(config, articulation, control_freq, sim_freq=sim_freq, scene=scene)
        # per-substep reads and drive targets on the SAPIEN objects (sapien_handles.py says why)
        self._px = sapien_object(articulation)
        self._px_joints = [sapien_object(joint) for joint in self.joints]
        self._qidx = self.active_joint_indices.cpu().numpy()
        self._dt = 1.0 / (self._sim_steps * control_freq)
        self._limits = np.asarray(self._px.get_qlimits(), dtype=np.float64)[self._qidx]

    def set_drive_property(self):
        n = len(self._px_joints)
        stiffness = np.broadcast_to(np.asarray(self.config.stiffness, dtype=np.float64), n)
        damping = np.broadcast_to(np.asarray(self.config.damping, dtype=np.float64), n)
        force_limit = np.broadcast_to(self.config.force_limit, n)
        armature = np.broadcast_to(np.asarray(self.config.armature, dtype=np.float64), n)
        if self.config.armature_from_drive:  # each drive's impedance over one physics step
            armature = armature + self._dt * (self._dt * stiffness + damping)
        for i, joint in enumerate(self._px_joints):
            joint.set_drive_properties(float(stiffness[i]), float(damping[i]), float(force_limit[i]), "force")
            joint.set_friction(float(self.config.friction))
            joint.set_armature([float(armature[i])])

    @property
    def sensed_qpos(self) -> np.ndarray:
        return np.asarray(self._px.get_qpos(), dtype=np.float64)[self._qidx]

    @property
    def sensed_qvel(self) -> np.ndarray:
        return np.asarray(self._px.get_qvel(), dtype=np.float64)[self._qidx]

    @property
    def last_drive_targets(self) -> np.ndarray:
        """The position targets last given to the drives, before the engine's clamp (as SAPIEN 2 reports them)."""
        return self._last_drive_targets.copy()

    def reset(self):
        qpos = self.sensed_qpos
        self._engine_targets = self._engine_velocity_targets = None  # what the drives were last given
        self._step = 0
        self._target_qpos = qpos.copy()
        self._last_drive_targets = qpos.copy()
        self._path = None
        self._path_vel = None
        self._apply(qpos, [0.0] * len(qpos) if self.config.set_target_velocity else None)

    def _apply(self, qpos, qvel=None, engine_qpos=None):
        """Drive targets for the next substep. The engine gets each position target clamped to its joint's
        limits (``engine_qpos``, precomputed along a plan), as PhysX 4.1 (SIMPLER's engine) clamps it inside
        the solver: a target past a limit pulls the joint onto the limit as onto any target, slowing it on the
        way (PhysX 5 keeps the target and stops the joint hard at the limit). The last drive targets stay
        unclamped, as SAPIEN 2 reports them."""
        self._last_drive_targets = np.asarray(qpos, dtype=np.float64)
        if engine_qpos is None:
            engine_qpos = self._clamped(self._last_drive_targets)
        # once a plan has reached its end every later substep repeats its last targets: the drives already hold
        # them, and setting a drive to the value it has changes nothing in the engine
        if engine_qpos == self._engine_targets and qvel == self._engine_velocity_targets:
            return
        self._engine_targets, self._engine_velocity_targets = engine_qpos, qvel
        for i, joint in enumerate(self._px_joints):
            joint.set_drive_target(engine_qpos[i])
            if qvel is not None:
                joint.set_drive_velocity_target(qvel[i])

    def _clamped(self, qpos: np.ndarray) -> list:
        return np.clip(qpos, self._limits[:, 0], self._limits[:, 1]).tolist()

    def _last_plan_end(self):
        """Position and velocity of the previous plan where the last control step ended, or None."""
        if self._path is None:
            return None
        end = min(self._sim_steps, len(self._path) - 1)
        return self._path[end], self._path_vel[end]

    def _plan(self, init_qpos, init_qvel):
        cfg = self.config
        init_qvel = np.clip(init_qvel, -cfg.vlim, cfg.vlim)
        self._path, self._path_vel = plan_joint_path(
            init_qpos, self._target_qpos, init_qvel, cfg.vlim, cfg.alim, cfg.jerklim, self._dt, self._sim_steps
        )
        self._engine_path = self._clamped(self._path)
        self._engine_path_vel = self._path_vel.tolist()
        self._step = 0

    def before_simulation_step(self):
        if self._path is None:
            return
        self._step += 1
        k = min(self._step, len(self._path) - 1)
        self._apply(self._path[k], self._engine_path_vel[k] if self.config.set_target_velocity else None,
                    self._engine_path[k])

    def get_state(self) -> dict:
        return {}


@dataclass
class _PlannedJointConfig(ControllerConfig):
    stiffness: list = field(default_factory=list)
    damping: list = field(default_factory=list)
    force_limit: list = field(default_factory=list)
    friction: float = 0.0
    armature: float = 0.0  # joint-space inertia added to each joint (kg m^2 for revolute joints)
    # add each joint's drive impedance over one physics step, dt * (dt * stiffness + damping), to its armature
    armature_from_drive: bool = False
    vlim: float = 1.5
    alim: float = 2.0
    jerklim: float = 50.0
    set_target_velocity: bool = False


# --------------------------------------------------------------------------------------------------
# Arm
# --------------------------------------------------------------------------------------------------
class EEDeltaPoseAlignPlannerController(_PlannedJointController):
    """``arm_pd_ee_delta_pose_align_interpolate_by_planner``: 6-D delta TCP pose, raw metres and radians."""

    config: "EEDeltaPoseAlignPlannerConfig"

    def __init__(self, config, articulation, control_freq, sim_freq=None, scene=None):
        super().__init__(config, articulation, control_freq, sim_freq=sim_freq, scene=scene)
        self._pinocchio = pinocchio_model(self._px)
        self._ee_link = sapien_object(articulation.links_map[config.ee_link])
        self._ee_index = self._px.get_links().index(self._ee_link)
        self._qmask = np.zeros(self._px.dof, dtype=bool)
        self._qmask[self._qidx] = True

    def _initialize_action_space(self):
        # normalize_action=False in SIMPLER: the bounds only describe the space, actions are not clipped
        low = np.array([-1.0] * 3 + [-np.pi / 2] * 3, dtype=np.float32)
        self.single_action_space = spaces.Box(low, -low, dtype=np.float32)

    def ee_pose_at_base(self) -> sapien.Pose:
        return self._px.get_root_pose().inv() * self._ee_link.entity_pose

    def set_action(self, action):
        delta = np.asarray(action, dtype=np.float64).reshape(-1)[:6]
        target_pose = ee_align_target(self.ee_pose_at_base(), delta)
        full_qpos = np.asarray(self._px.get_qpos(), dtype=np.float64)
        qpos, success, _ = self._pinocchio.compute_inverse_kinematics(
            self._ee_index, target_pose, initial_qpos=full_qpos, active_qmask=self._qmask, max_iterations=100
        )
        self._target_qpos = np.asarray(qpos, dtype=np.float64)[self._qidx] if success else self.sensed_qpos
        self.last_ik_success = bool(success)
        # use_target=False: plan from the last plan's terminal waypoint (the sensed state on the first step)
        last = self._last_plan_end()
        self._plan(*(last if last is not None else (self.sensed_qpos, self.sensed_qvel)))


@dataclass
class EEDeltaPoseAlignPlannerConfig(_PlannedJointConfig):
    ee_link: str = "link_gripper_tcp"
    controller_cls = EEDeltaPoseAlignPlannerController


# --------------------------------------------------------------------------------------------------
# Gripper
# --------------------------------------------------------------------------------------------------
class GripperDeltaTargetPlannerController(_PlannedJointController):
    """``gripper_pd_joint_target_delta_pos_interpolate_by_planner``: one action drives both fingers.

    Each control step plans from the sensed finger positions (SIMPLER's ``use_target=True``) and, as SIMPLER
    does, from the sensed finger velocity clipped to the planner's limit. What "sensed velocity" means had to
    be measured, because the two engines report a blocked finger's velocity differently:

    - moving freely or pressed against the other finger, SAPIEN 2 reports the finger's true velocity, so the
      port uses the finger's motion over the last substep (SAPIEN 3's reported velocity there carries PhysX
      5's position-correction bias: -9 rad/s for a finger at rest on the other one);
    - pressing on an object, SAPIEN 2 reports +0.5 to +3 rad/s (PhysX 4's bias, clipped to +1: the next
      plan keeps closing) where SAPIEN 3 reports about -1 rad/s (a plan from it opens the gripper mid-grasp)
      and the true velocity is about 0 (a plan from it squeezes too little to lift); the port starts from
      the previous plan's velocity at the end of the last control step (+0.6 to +1 rad/s), which
      reproduces SIMPLER's coke-can grasps (``fidelity.replay``, README "What is matched to SIMPLER"). On
      the heavier YCB targets SAPIEN 2 reports 0.2-0.5 rad/s there (PhysX 4.1's solver residual, which scales
      with the object's mass), so SIMPLER squeezes them about half as hard (``fidelity.squeeze``).

    ``pressing_velocity``, when set, replaces that start while a finger presses an object: a callable returning
    one velocity per finger joint (``fidelity.squeeze`` replays SIMPLER's reported ones through it).
    """

    config: "GripperDeltaTargetPlannerConfig"

    def __init__(self, config, articulation, control_freq, sim_freq=None, scene=None):
        super().__init__(config, articulation, control_freq, sim_freq=sim_freq, scene=scene)
        links = self._px.get_links()
        self._finger_bodies = {id(link) for link in links if link.name.endswith(tuple(config.finger_links))}
        self._robot_bodies = {id(link) for link in links}
        self._qpos_before_substep = None
        self.pressing_velocity = None

    def _initialize_action_space(self):
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def reset(self):
        super().reset()
        self._qpos_before_substep = None
        self._substeps_left = self._sim_steps

    def before_simulation_step(self):
        # only the last substep's motion is read (finger_velocity, at the next action): the positions are read
        # before that one, not before every substep
        self._substeps_left -= 1
        if self._substeps_left <= 0:
            self._qpos_before_substep = self.sensed_qpos
        super().before_simulation_step()

    def finger_velocity(self) -> np.ndarray:
        """The fingers' motion over the last substep (the reported velocity before the first one)."""
        if self._qpos_before_substep is None:
            return self.sensed_qvel
        return (self.sensed_qpos - self._qpos_before_substep) / self._dt

    def fingers_touch_object(self) -> bool:
        """A finger link touches something that is not the robot (contact impulse after the last substep)."""
        for contact in self.scene.px.get_contacts():
            ids = [id(body) for body in contact.bodies]
            on_finger = [i in self._finger_bodies for i in ids]
            if any(on_finger) and not all(i in self._robot_bodies for i in ids):
                if any(np.any(point.impulse) for point in contact.points):
                    return True
        return False

    def set_action(self, action):
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        delta = self.config.scale * a  # normalize_action: [-1, 1] -> [-1.31, 1.31]
        previous_target = self._target_qpos
        target = self._last_drive_targets + delta  # delta_target_from_last_drive_target
        limits = np.asarray(self._px.get_qlimits(), dtype=np.float64)[self._qidx]
        target = np.clip(target, limits[:, 0] - self.config.clip_margin, limits[:, 1] + self.config.clip_margin)
        if abs(delta) < self.config.small_action:  # small_action_repeat_last_target
            target = previous_target.copy()
        self._target_qpos = target
        last = self._last_plan_end()
        pressing = last is not None and self.fingers_touch_object()
        if pressing:
            start = last[1] if self.pressing_velocity is None else np.asarray(self.pressing_velocity(), dtype=float)
        else:
            start = self.finger_velocity()
        self._plan(self.sensed_qpos, start)
        self._substeps_left = self._sim_steps


@dataclass
class GripperDeltaTargetPlannerConfig(_PlannedJointConfig):
    finger_links: list = field(default_factory=list)  # link name suffixes whose contacts tell "pressing"
    scale: float = 1.31
    clip_margin: float = 0.01
    small_action: float = 1e-3
    controller_cls = GripperDeltaTargetPlannerController
