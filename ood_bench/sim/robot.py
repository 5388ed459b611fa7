"""The static Google robot of SIMPLER's visual-matching scenes, as a ManiSkill3 agent.

ManiSkill3's own ``googlerobot`` agent loads the mobile URDF with no controllers, no finger friction and
the "manual tuned" camera intrinsics; this agent is SIMPLER's ``google_robot_static``
(simpler-env/ManiSkill2_real2sim ``agents/configs/google_robot/defaults.py`` and ``robots/googlerobot.py``):
fixed-wheel URDF in one of four texture variants, per-link friction materials and patch radii, SIMPLER's
controller gains, the overhead camera with fx = fy = 425, cx = 320, cy = 256 at 640x512, and
passive-force compensation (gravity + Coriolis) on every substep instead of ManiSkill3's gravity switch-off.
"""

from __future__ import annotations

import numpy as np
import sapien
from mani_skill.agents.base_agent import BaseAgent, Keyframe
from mani_skill.agents.registration import register_agent
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils.sapien_utils import set_articulation_render_material

from ..benchmark import assets, suites
from .controllers import EEDeltaPoseAlignPlannerConfig, GripperDeltaTargetPlannerConfig
from .handles import sapien_object
from .robot_urdf import simulated_urdf
from .shading import overhead_shader_config
from .torsion import FingerTorsion

CONTROL_MODE = "arm_pd_ee_delta_pose_align_interpolate_by_planner_gripper_pd_joint_target_delta_pos_interpolate_by_planner"

ARM_JOINTS = ["joint_torso", "joint_shoulder", "joint_bicep", "joint_elbow", "joint_forearm", "joint_wrist",
              "joint_gripper", "joint_head_pan", "joint_head_tilt"]
GRIPPER_JOINTS = ["joint_finger_right", "joint_finger_left"]
ARM_STIFFNESS = [1700.0, 1737.0471680861954, 979.975871856535, 930.0, 1212.154500274304, 432.96500923932535,
                 468.0013365498738, 2000, 2000]
ARM_DAMPING = [1059.9791902443303, 1010.4720585373592, 767.2803161582076, 680.0, 674.9946964336588,
               274.613381336198, 340.532560578637, 900, 900]
ARM_FORCE_LIMIT = [300, 300, 100, 100, 100, 100, 100, 100, 100]
# Finger joint armature (kg m^2), identified against SIMPLER's closing-on-nothing probes (README, "What is matched
# to SIMPLER"): SAPIEN 2 has no armature, but PhysX 5's solver moves the light finger chain (0.05 kg) under
# fingertip and object contact where PhysX 4's holds it, and it pushes the arm through the finger-finger contact.
FINGER_ARMATURE = 0.001
# The arm joints get their drive's impedance over one physics step as armature, dt * (dt * k + d) (0.5-2.1
# kg m^2): PhysX 5 at 25 iterations lets a squeezing hand's contact impulses move the free arm chain a little
# every substep, so a hand holding a can crept 0.15-0.31 mm per control step where SIMPLER's holds still (README,
# "What is matched to SIMPLER"). The added inertia's time constant (armature / damping) is one physics step, so
# free arm motion stays within 0.5 mm of SIMPLER's.
ARM_ARMATURE_FROM_DRIVE = True
# SIMPLER's finger drive gains, scaled by the factor that makes a blocked finger push as hard as in SIMPLER
# (identified on the scripted grasps: the mean finger-object contact impulse while closing, per orientation)
GRIPPER_STIFFNESS, GRIPPER_DAMPING = 200.0, 8.0
FINGER_STALL_SCALE = 0.23
# The finger links' torsional friction (their patch radii below) applied as SIMPLER's PhysX 4.1 applies it, to
# every finger contact patch, where PhysX 5.3 applies it to almost none (``torsion.py``; docs: fidelity page, fix 7).
# Off: open loop it lifts more laid-vertically cans than SIMPLER does, and the oracle's episodes have not been re-run
# under it; set it before building an env.
FINGER_TORSION = False
# PhysX 4.1's torsion angle is taken in the finger's body frame (its centre-of-mass frame), and its sign depends on
# that frame. For these two links SIMPLER's SAPIEN 2.2.2 turns the URDF inertia into a principal frame that does not
# reproduce it (R diag(I) R^T in the link frame is not the URDF's tensor; SAPIEN 3's is): their ``cmass_local_pose``
# rotations there, [w, x, y, z] (the tips' and nails' agree with SAPIEN 3's)
SIMPLER_FINGER_BODY_FRAMES = {
    "link_finger_right": (0.04311329126358032, -0.20311376452445984, 0.9568859934806824, 0.20311395823955536),
    "link_finger_left": (0.04311329126358032, -0.20311376452445984, 0.9568859934806824, 0.20311395823955536),
}

# SIMPLER's initial qpos, by joint name (SAPIEN 3 orders the active joints differently from SAPIEN 2)
INIT_QPOS = {
    "joint_torso": -0.2639457174606611, "joint_shoulder": 0.0831913360274175, "joint_bicep": 0.5017611504652179,
    "joint_elbow": 1.156859026208673, "joint_forearm": 0.028583671314766423, "joint_wrist": 1.592598203487462,
    "joint_gripper": -1.080652960128774, "joint_finger_right": 0.0, "joint_finger_left": 0.0,
    "joint_head_pan": -0.00285961, "joint_head_tilt": 0.7851361,
}
BASE_POSE = sapien.Pose(p=[0.35, 0.20, 0.06205 + 0.017], q=[0, 0, 0, 1])  # faces -x, toward the table
PARKED_POSE = sapien.Pose(p=[-10.0, 0.0, 0.0])  # where the robot waits while objects settle
START_KEYFRAME = "simpler_start"

FINGER_LINKS = {"left": ("link_finger_left", "link_finger_tip_left"),
                "right": ("link_finger_right", "link_finger_tip_right")}
FINGER_CONTACT_LINKS = [name for pair in FINGER_LINKS.values() for name in pair] + [
    "link_finger_nail_left", "link_finger_nail_right"]
# the links that come near the objects on the table as the gripper reaches down (the scripted oracle keeps them clear)
GRIPPER_BODY_LINKS = ["link_wrist", "link_gripper"] + FINGER_CONTACT_LINKS
TCP_LINK = "link_gripper_tcp"
CAMERA_UID = "overhead_camera"
CAMERA_INTRINSIC = np.array([[425.0, 0.0, 320.0], [0.0, 425.0, 256.0], [0.0, 0.0, 1.0]])
CAMERA_SIZE = (640, 512)
# SIMPLER's camera planes (ManiSkill2's CameraConfig defaults): where the arm comes within 0.1 m of the camera, the
# near plane cuts the closest link open and the table shows through it in SIMPLER's frame, so it must here too
CAMERA_NEAR, CAMERA_FAR = 0.1, 10.0
# SIMPLER overrides every robot render material (CustomSceneEnv._load_agent, unless disable_bad_material): the arm's
# specular highlights in its frames come from this, not from the meshes' own materials
ROBOT_RENDER_MATERIAL = dict(specular=0.9, roughness=0.3)


def urdf_relative_path(texture: str) -> str:
    if texture not in suites.robot_textures():
        raise ValueError(f"unknown robot texture {texture!r}; choose one of {', '.join(suites.robot_textures())}")
    suffix = "" if texture == "none" else f"_{texture}"
    return f"{assets.ROBOT_DESCRIPTION}/google_robot_meta_sim_fix_wheel_fix_fingertip{suffix}.urdf"


def _material(static, dynamic):
    return dict(static_friction=static, dynamic_friction=dynamic, restitution=0.0)


def _link(material, radius):
    return dict(material=material, patch_radius=radius, min_patch_radius=radius)


URDF_CONFIG = dict(
    _materials=dict(finger=_material(2.0, 2.0), nail=_material(0.1, 0.1), base=_material(0.1, 0.0),
                    wheel=_material(1.0, 0.0)),
    link=dict(
        link_base=_link("base", 0.1), link_wheel_left=_link("wheel", 0.1), link_wheel_right=_link("wheel", 0.1),
        link_finger_left=_link("finger", 0.1), link_finger_right=_link("finger", 0.1),
        link_finger_tip_left=_link("finger", 0.1), link_finger_tip_right=_link("finger", 0.1),
        link_finger_nail_left=_link("nail", 0.01), link_finger_nail_right=_link("nail", 0.01),
    ),
)


class GoogleRobotStatic(BaseAgent):
    """SIMPLER's ``google_robot_static``; one registered subclass per texture variant (``agent_uid``)."""

    uid = "ood_bench_google_robot_static"
    texture = "none"
    fix_root_link = True
    load_multiple_collisions = True
    urdf_config = URDF_CONFIG

    def __init__(self, *args, **kwargs):
        # SIMPLER's URDF without the 15 empty frames fixed to the base (robot_urdf.py)
        self.urdf_path = str(simulated_urdf(assets.raw_file(assets.SIMPLER_REPO, urdf_relative_path(self.texture))))
        super().__init__(*args, **kwargs)

    @property
    def _controller_configs(self):
        arm = EEDeltaPoseAlignPlannerConfig(
            ARM_JOINTS, stiffness=ARM_STIFFNESS, damping=ARM_DAMPING, force_limit=ARM_FORCE_LIMIT,
            vlim=1.5, alim=2.0, jerklim=50.0, set_target_velocity=False, ee_link=TCP_LINK,
            armature_from_drive=ARM_ARMATURE_FROM_DRIVE,
        )
        gripper = GripperDeltaTargetPlannerConfig(
            GRIPPER_JOINTS, stiffness=GRIPPER_STIFFNESS * FINGER_STALL_SCALE, damping=GRIPPER_DAMPING * FINGER_STALL_SCALE,
            force_limit=[60, 60], armature=FINGER_ARMATURE, finger_links=FINGER_CONTACT_LINKS,
            vlim=1.0, alim=7.0, jerklim=50.0, set_target_velocity=True,
        )
        # gravity stays on: passive forces are balanced explicitly in before_simulation_step
        return {CONTROL_MODE: dict(arm=arm, gripper=gripper, balance_passive_force=False)}

    @property
    def _sensor_configs(self):
        return [CameraConfig(
            uid=CAMERA_UID, pose=sapien.Pose(q=[0.5, 0.5, -0.5, 0.5]), width=CAMERA_SIZE[0], height=CAMERA_SIZE[1],
            intrinsic=CAMERA_INTRINSIC, near=CAMERA_NEAR, far=CAMERA_FAR, mount=self.robot.links_map["link_camera"],
            shader_config=overhead_shader_config(),
        )]

    def _after_init(self):
        self.tcp = self.robot.links_map[TCP_LINK]
        names = [j.name for j in self.robot.active_joints]
        # SIMPLER's start (its initial qpos by joint name, the base facing the table) as the agent's keyframe
        self.keyframes = {START_KEYFRAME: Keyframe(pose=BASE_POSE, qpos=np.array([INIT_QPOS[n] for n in names]))}
        self.finger_qpos_index = [names.index(n) for n in GRIPPER_JOINTS]
        self._px_robot = sapien_object(self.robot)  # every substep: numpy on the SAPIEN object, no tensors
        links = self._px_robot.get_links()
        fingers = [link for link in links if link.name.endswith(tuple(FINGER_CONTACT_LINKS))]
        self.finger_torsion = (FingerTorsion(self.scene.px, fingers, links, SIMPLER_FINGER_BODY_FRAMES)
                              if FINGER_TORSION else None)
        set_articulation_render_material(self._px_robot, **ROBOT_RENDER_MATERIAL)

    def before_simulation_step(self):
        if self.finger_torsion is not None:
            self.finger_torsion.update()
        self.controller.before_simulation_step()
        self._px_robot.set_qf(self._px_robot.compute_passive_force(gravity=True, coriolis_and_centrifugal=True))

    def fixed_links(self) -> list:
        """The links that cannot move: the root (fixed to the world) and those fixed to it by fixed joints."""
        fixed = [self.robot.root]
        for link in self.robot.get_links():
            joint = sapien_object(link).joint
            if joint.type == "fixed" and joint.parent_link is not None and joint.parent_link.name in \
                    {sapien_object(f).name for f in fixed}:
                fixed.append(link)
        return fixed

    # ---- state used by the env, the metrics and the scripted policy ----
    def base_pose(self) -> sapien.Pose:
        return self.robot.pose.sp

    def tcp_pose_at_base(self) -> sapien.Pose:
        return self.base_pose().inv() * self.tcp.pose.sp

    def finger_qpos(self) -> np.ndarray:
        return np.asarray(self.robot.get_qpos()[0], dtype=np.float64)[self.finger_qpos_index]

    def place(self) -> None:
        """Put the robot at SIMPLER's start (the agent's keyframe), at rest."""
        start = self.keyframes[START_KEYFRAME]
        dof = len(start.qpos)
        self.robot.set_root_pose(start.pose)
        self.robot.set_qpos(start.qpos)
        self.robot.set_qvel(np.zeros(dof))
        self.robot.set_qf(np.zeros(dof))


def agent_uid(texture: str) -> str:
    """The registered uid of one texture variant's agent (``robot_uids`` of a ManiSkill env)."""
    urdf_relative_path(texture)  # validates the name
    return f"{GoogleRobotStatic.uid}_{texture}"


for _texture in suites.robot_textures():  # one agent per texture variant, registered as ManiSkill's own are
    register_agent()(type(f"GoogleRobotStatic_{_texture}", (GoogleRobotStatic,),
                          {"uid": agent_uid(_texture), "texture": _texture}))
