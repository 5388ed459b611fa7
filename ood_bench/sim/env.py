"""The pick environment: SIMPLER's Google-robot pick-coke-can visual-matching scene on ManiSkill3.

One class serves every target in the catalogue. An episode is given by an ``EpisodeSpec`` (target, its
xy and orientation, robot texture variant, distractors with poses, seed): the objects are dropped from
0.5 m above the table and settled exactly as SIMPLER does, then the robot is placed, and the first
observation is rendered with no further simulation step. The observation's overhead image is
green-screened with SIMPLER's real photo: robot and objects stay rendered, table and floor are replaced.

Physics and control run at the protocol's frequencies (``scenes/suites.yaml``: 513 Hz and 3 Hz, SIMPLER's
RT-1 / OpenVLA protocol); another protocol comes through ManiSkill's ``sim_config``, e.g. Octo's
``PickEnv(sim_config=dict(sim_freq=501, control_freq=3))``, which also sets settling steps and substeps.

Reset options: ``{"episode": EpisodeSpec | dict}``, or partial overrides of the env's defaults:
``{"obj_init_xy": (x, y), "robot_texture": str, "orientation": str}``.
"""

from __future__ import annotations

import gc

import numpy as np
import sapien
import torch
from gymnasium.utils import seeding as gym_seeding
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.utils.structs.types import DefaultMaterialsConfig, SceneConfig, SimConfig

from ..benchmark import catalogue, protocol
from ..benchmark.episode import (
    COKE_CAN_ORIENTATIONS,
    IDENTITY_QUAT,
    SIMPLER_DROP_HEIGHT,
    SIMPLER_XY_RANGE,
    EpisodeSpec,
    PlacedObject,
)
from ..benchmark.layouts import SceneGeometry
from . import footprints, scene, settle
from .actors import build_actor
from .contacts import target_contacts
from .handles import rigid_body, sapien_object
from .metrics import PickProgress, is_grasped
from .robot import CAMERA_SIZE, CAMERA_UID, CONTROL_MODE, FINGER_LINKS, GRIPPER_BODY_LINKS, PARKED_POSE, agent_uid
from .slide_friction import SlideFriction

PROTOCOL = protocol.default()  # the default sim and control frequency (scenes/suites.yaml)
SLIDE_FRICTION = False  # PhysX 4.1's friction across a slide on the table (slide_friction.py; fidelity page, fix 8)


def _pose7(pose: sapien.Pose) -> np.ndarray:
    return np.concatenate([pose.p, pose.q]).astype(np.float32)


class PickEnv(BaseEnv):
    """
    **Task Description:**
    The static Google robot picks up one object from the table in SIMPLER's visual-matching *pick coke can*
    scene, following the instruction ``"pick <object>"`` (``get_language_instruction()``). The object is any
    catalogue object (``assets/simpler``, ``assets/ycb``): the coke can lying horizontally, vertically or standing
    (paper Table I) or a YCB pear, mustard bottle or tomato soup can, alone or among 3-5 distractors
    (Table II). One CPU environment, as SIMPLER runs.

    **Observation and Action:**
    - observation (``obs_mode="rgb+segmentation"``, the default): the overhead camera's 640x512 image in
      ``obs["sensor_data"]["overhead_camera"]["rgb"]``, green-screened with SIMPLER's real photo (robot and
      objects rendered, everything else the photo), its segmentation, the agent's qpos / qvel, and in
      ``obs["extra"]`` privileged state (TCP and target poses in the robot-base frame, the target's half
      extents, footprint and settled height, finger qpos, the open gripper's collision shapes) that only the
      scripted oracle reads; ``privileged_state()`` adds the other objects' footprints. ``"state_dict"`` drops the
      images; ``render_mode="rgb_array"`` returns the same green-screened frame.
    - action (7,), SIMPLER's ``arm_pd_ee_delta_pose_align_interpolate_by_planner`` and
      ``gripper_pd_joint_target_delta_pos_interpolate_by_planner`` (``ood_bench/sim/controllers.py``), one per
      control step (3 Hz, 171 physics substeps):

      | index | what | unit | range | frame |
      |---|---|---|---|---|
      | 0-2 | TCP translation | m | [-1, 1] | robot base |
      | 3-5 | TCP rotation, axis-angle | rad | [-pi/2, pi/2] | about the TCP, base-aligned axes |
      | 6 | gripper, relative to its last target | 1 | [-1, 1], +1 closes | finger joints (x 1.31 rad) |

    - privileged state (``obs["extra"]``, robot-base frame): ``tcp_pose_at_base``, ``target_pose_at_base``,
      ``target_pose`` (world), ``target_half_extents``, ``target_height_after_settle``, ``finger_qpos``,
      ``base_pose``, ``open_gripper_hulls_at_tcp``, ``target_footprint_at_base``, ``target_z_range_at_base``;
      ``privileged_state()`` adds ``obstacle_footprints_at_base`` and ``obstacle_z_ranges_at_base``.

    **Reset Options:**
    - ``{"episode": EpisodeSpec | dict}``: the whole episode (target, its xy and orientation, robot texture,
      distractors, seed), e.g. ``suites.find_episode("single/pear/004").spec``; or partial overrides of the
      env's defaults (its constructor's keyword arguments):
    - ``"obj_init_xy": (x, y)``, ``"orientation": "horizontal" | "vertical" | "standing"`` (the coke can),
      ``"robot_texture"`` (one of ``scenes/suites.yaml``'s ``robot_textures``), ``"random_xy": True`` (an xy
      drawn in SIMPLER's grid range from the seed).
    Every reset builds a fresh scene, drops the objects from 0.5 m and settles them as SIMPLER does (tilt
    locked for 0.5 s, free for 0.5 s, 1.5 s more while the target moves; ``ood_bench/sim/settle.py``), then places
    the robot: the same spec gives the same episode, whatever ran before it. ``seed`` seeds ``np_random`` as
    Gymnasium expects.

    **Success Conditions:**
    SIMPLER's, evaluated after every step (``ood_bench/sim/metrics.py``): the target is lifted (more than 1 cm above
    its settled height, touching nothing but the robot) at the step, or has been lifted more than 2 cm for
    at least 5 steps. ``info`` also has ``is_grasped`` (both fingers in contact, impulse >= 1e-6, within 80
    degrees of their opening direction), ``consecutive_grasp`` (5 steps), ``lifted_object`` and
    ``episode_stats`` (``grasped`` and ``consec_grasp`` at any step, ``n_lift_significant``).

    **When an episode ends:**
    at the benchmark's horizon (``scenes/suites.yaml``, 80 steps): the registered ids truncate there
    (``gym.make(..., max_episode_steps=N)`` for another), and the runner, as SimplerEnv's loop, also ends it on the
    policy's predicted termination. ``terminated`` is ManiSkill's (``success`` at the step); neither the runner nor
    SIMPLER ends an episode on it: the metrics' value at the last step counts.

    **Version History:**
    - v0 (ood-bench 0.1): SIMPLER's visual-matching scene, robot, controllers and metrics on ManiSkill 3.0.1 /
      SAPIEN 3.0.3, with ReVLA's YCB targets and distractor layouts.
    """

    metadata = {**BaseEnv.metadata, "render_fps": PROTOCOL.control_freq}
    SUPPORTED_OBS_MODES = ["rgb+segmentation", "state_dict", "none"]
    SUPPORTED_REWARD_MODES = ["sparse", "none"]
    _gc_frozen = False  # the objects alive at the first env (torch, SAPIEN, ...) are frozen, once per process

    def __init__(self, *args, target: str = "coke_can", orientation: str = "", obj_init_xy=(-0.235, 0.20),
                 robot_texture: str = "none", distractors=(), episode=None, overlay: bool = True, **kwargs):
        if episode is None:
            quat = COKE_CAN_ORIENTATIONS.get(orientation, IDENTITY_QUAT)
            episode = EpisodeSpec(target=PlacedObject(target, tuple(obj_init_xy), quat), robot_texture=robot_texture,
                                  orientation=orientation,
                                  distractors=tuple(d if isinstance(d, PlacedObject) else PlacedObject.from_dict(d)
                                                    for d in distractors))
        self._default_episode = episode if isinstance(episode, EpisodeSpec) else EpisodeSpec.from_dict(episode)
        self._validate(self._default_episode)
        self._episode = self._default_episode
        self._overlay_enabled = overlay
        self._overlay = None
        self._keep_ids = None
        self.progress = PickProgress()
        self._last_eval = None
        kwargs.setdefault("obs_mode", "rgb+segmentation")
        kwargs.setdefault("control_mode", CONTROL_MODE)
        kwargs.setdefault("sim_backend", "physx_cpu")
        if not torch.cuda.is_available():
            kwargs.setdefault("render_backend", "cpu")
        kwargs["robot_uids"] = agent_uid(self._episode.robot_texture)
        if not PickEnv._gc_frozen:  # ManiSkill's gc.collect() at every reset's reconfigure then skips the imports
            gc.freeze()
            PickEnv._gc_frozen = True
        super().__init__(*args, **kwargs)

    # ------------------------------------------------------------------ configuration
    @property
    def _default_sim_config(self):
        # SIMPLER runs with PCM off; on PhysX 5 PCM on reproduces its grasps (README "What is matched to SIMPLER")
        return SimConfig(
            sim_freq=PROTOCOL.sim_freq, control_freq=PROTOCOL.control_freq,
            scene_config=SceneConfig(solver_position_iterations=25, solver_velocity_iterations=1, enable_pcm=True,
                                     contact_offset=0.02, enable_tgs=True),
            default_materials_config=DefaultMaterialsConfig(static_friction=1.0, dynamic_friction=1.0, restitution=0.0),
        )

    @property
    def _default_human_render_camera_configs(self):
        return []  # the overhead camera is what a person and a policy look at

    @staticmethod
    def _validate(spec: EpisodeSpec):
        for object_id in spec.object_ids:
            catalogue.get(object_id)
        agent_uid(spec.robot_texture)

    # ------------------------------------------------------------------ reset
    def episode_from_options(self, options: dict, seed=None) -> EpisodeSpec:
        if options.get("episode") is not None:
            spec = options["episode"]
            spec = spec if isinstance(spec, EpisodeSpec) else EpisodeSpec.from_dict(spec)
        else:
            base = self._default_episode
            target = base.target
            if "orientation" in options:
                target = PlacedObject(target.object_id, target.xy, COKE_CAN_ORIENTATIONS[options["orientation"]])
            if options.get("obj_init_xy") is not None:
                target = PlacedObject(target.object_id, tuple(float(v) for v in options["obj_init_xy"]), target.quat)
            elif options.get("random_xy"):
                rng = np.random.default_rng(seed)
                target = PlacedObject(target.object_id, tuple(float(rng.uniform(*r)) for r in SIMPLER_XY_RANGE), target.quat)
            spec = EpisodeSpec(target=target, robot_texture=options.get("robot_texture", base.robot_texture),
                               orientation=options.get("orientation", base.orientation), distractors=base.distractors,
                               seed=base.seed if seed is None else int(np.ravel([seed])[0]))
        self._validate(spec)
        return spec

    def reset(self, seed=None, options=None):
        if seed is not None:  # gymnasium's np_random, as gym.Env.reset seeds it (ManiSkill's reset does not)
            self._np_random, self._np_random_seed = gym_seeding.np_random(int(np.ravel([seed])[0]))
        options = dict(options or {})
        spec = self.episode_from_options(options, seed)
        self._episode = spec
        # a fresh scene at every reset makes an episode independent of the ones before it: a spec gives
        # bit-identical results whether it runs first, after others, serially or in a worker
        options["reconfigure"] = True
        self.robot_uids = agent_uid(spec.robot_texture)
        return super().reset(seed=spec.seed if seed is None else seed, options=options)

    def _load_agent(self, options: dict):
        super()._load_agent(options, PARKED_POSE)

    def _load_scene(self, options: dict):
        self.table, self.ground = scene.build_table_and_ground(self.scene)
        phys = catalogue.physics()
        self.target = None
        self.distractor_actors = []
        self.object_half_extents = {}
        for i, placed in enumerate((self._episode.target,) + self._episode.distractors):
            name = placed.object_id if i == 0 else f"distractor_{i}_{placed.object_id}"
            actor, files = build_actor(self.scene, catalogue.get(placed.object_id), name,
                                               initial_xyz=(-5.0 - i, 5.0, 0.5))
            actor.set_linear_damping(phys["linear_damping"])
            actor.set_angular_damping(phys["angular_damping"])
            self.object_half_extents[name] = np.asarray(files["half_extents"], dtype=np.float32)
            if i == 0:
                self.target = actor
            else:
                self.distractor_actors.append(actor)

    def _load_lighting(self, options: dict):
        scene.add_lighting(self.scene)

    def _after_reconfigure(self, options):
        keep = [link.per_scene_id for link in self.agent.robot.get_links()]
        keep += [actor.per_scene_id for actor in [self.target] + self.distractor_actors]
        self._keep_ids = torch.unique(torch.cat([torch.as_tensor(k).reshape(-1) for k in keep])).cpu().numpy()
        if self._overlay_enabled and self._overlay is None:
            self._overlay = scene.load_overlay(*CAMERA_SIZE)
        # the SAPIEN bodies that contacts name (the metrics match contacts against them)
        links = self.agent.robot.links_map
        self._target_body = rigid_body(self.target)
        self._finger_bodies = {side: tuple(sapien_object(links[n]) for n in names) for side, names in FINGER_LINKS.items()}
        self._robot_bodies = set(id(sapien_object(link)) for link in self.agent.robot.get_links())
        # each object's collision vertices in its own frame (its footprint in the privileged state)
        self._footprints = footprints.ObjectFootprints({a.name: footprints.collision_points(rigid_body(a))
                                                        for a in [self.target] + self.distractor_actors})
        scene.ignore_fixed_pairs([self.table, self.ground], self.agent.fixed_links())
        self.slide_friction = SlideFriction.for_scene(self.scene.px, self.sim_config) if SLIDE_FRICTION else None

    def _before_simulation_step(self):
        if self.slide_friction is not None:
            self.slide_friction.update()

    def _initialize_episode(self, env_idx, options: dict):
        spec = self._episode
        self.agent.robot.set_root_pose(PARKED_POSE)
        drop_z = scene.TABLE_TOP_Z + SIMPLER_DROP_HEIGHT
        dropped = [(self.target, spec.target, settle.TARGET_LOCK)]
        dropped += [(a, p, settle.DISTRACTOR_LOCK) for a, p in zip(self.distractor_actors, spec.distractors)]
        placed = [(actor, settle.pose_above_table(p.xy, drop_z, p.quat), lock) for actor, p, lock in dropped]
        settle.drop_and_settle(self.scene.px, self.sim_freq, placed, self.target)
        target = self.target
        self.target_height_after_settle = float(target.pose.p[0, 2])
        self.settled_poses = {actor.name: _pose7(actor.pose.sp) for actor, _, _ in placed}
        self.agent.place()
        self.open_gripper_hulls = self._gripper_hulls_at_tcp()
        self.progress = PickProgress()
        self._last_eval = self.progress.initial_info()

    # ------------------------------------------------------------------ evaluation
    def contact_state(self):
        """(impulses on each finger link from the target, target touches something other than the robot)."""
        return target_contacts(self.scene.px.get_contacts(), self._target_body, self._finger_bodies, self._robot_bodies)

    def open_directions(self):
        return {side: tuple(pair_link.entity_pose.to_transformation_matrix()[:3, 1] for pair_link in pair)
                for side, pair in self._finger_bodies.items()}

    def _gripper_hulls_at_tcp(self) -> np.ndarray:
        """Vertices of every convex collision shape of the gripper's links in the TCP frame, now (S, M, 3)."""
        links = self.agent.robot.links_map
        return footprints.hulls_in_frame([sapien_object(links[name]) for name in GRIPPER_BODY_LINKS],
                                         self.agent.tcp.pose.sp).astype(np.float32)

    def _footprint_at_base(self, actor, to_base: np.ndarray):
        return self._footprints.at(actor.name, to_base, actor.pose.sp.to_transformation_matrix())

    def _after_control_step(self):
        impulses, touching_other = self.contact_state()
        grasped = is_grasped(impulses, self.open_directions())
        height = float(self.target.pose.p[0, 2]) - self.target_height_after_settle
        self._last_eval = self.progress.update(grasped, touching_other, height)

    def evaluate(self) -> dict:
        if self._last_eval is None:
            return {}
        out = {k: torch.tensor([v]) for k, v in self._last_eval.items() if k != "episode_stats"}
        out["episode_stats"] = {k: torch.tensor([v]) for k, v in self._last_eval["episode_stats"].items()}
        return out

    def compute_sparse_reward(self, obs, action, info):
        return info["success"].float()

    # ------------------------------------------------------------------ observation
    def privileged_state(self) -> dict:
        """Simulator state for the scripted policy and for tests (numpy, robot-base frame where noted). Besides the
        TCP and the target pose: the open gripper (``open_gripper_hulls_at_tcp``: the vertices of each of its links'
        convex collision shapes in the TCP frame, S x M x 3, at the initial qpos) and where the objects are
        (``target_footprint_at_base`` and, N x ..., ``obstacle_footprints_at_base``: plan-view polygons,
        ``*_z_range_at_base``: [bottom, top]; ``ood_bench/sim/footprints.py``). The obstacles are every other object,
        none without distractors; their count varies between episodes, so they stay out of ``obs["extra"]``."""
        base = self.agent.base_pose()
        target_pose = self.target.pose.sp
        to_base = base.inv().to_transformation_matrix()
        target_footprint, target_z = self._footprint_at_base(self.target, to_base)
        obstacles = [self._footprint_at_base(a, to_base) for a in self.distractor_actors]
        return dict(
            tcp_pose_at_base=_pose7(self.agent.tcp_pose_at_base()),
            target_pose_at_base=_pose7(base.inv() * target_pose),
            target_pose=_pose7(target_pose),
            target_half_extents=self.object_half_extents[self.target.name],
            target_height_after_settle=np.float32(self.target_height_after_settle),
            finger_qpos=self.agent.finger_qpos().astype(np.float32),
            base_pose=_pose7(base),
            open_gripper_hulls_at_tcp=self.open_gripper_hulls,
            target_footprint_at_base=target_footprint.astype(np.float32),
            target_z_range_at_base=target_z.astype(np.float32),
            obstacle_footprints_at_base=np.array([f for f, _ in obstacles], dtype=np.float32).reshape(
                -1, footprints.FOOTPRINT_SIDES, 2),
            obstacle_z_ranges_at_base=np.array([z for _, z in obstacles], dtype=np.float32).reshape(-1, 2),
        )

    OBSTACLE_STATE = ("obstacle_footprints_at_base", "obstacle_z_ranges_at_base")  # sizes vary: not in obs["extra"]

    def _get_obs_extra(self, info: dict):
        return {k: torch.tensor(np.asarray(v)).reshape(1, -1) for k, v in self.privileged_state().items()
                if k not in self.OBSTACLE_STATE}  # copies

    def _get_obs_sensor_data(self, apply_texture_transforms: bool = True) -> dict:
        obs = super()._get_obs_sensor_data(apply_texture_transforms)
        if CAMERA_UID in obs and "segmentation" in obs[CAMERA_UID]:
            cam = obs[CAMERA_UID]
            cam["rgb"] = self._green_screen(cam["rgb"], cam["segmentation"])
        return obs

    def _green_screen(self, rgb: torch.Tensor, segmentation: torch.Tensor) -> torch.Tensor:
        if self._overlay is None:
            return rgb
        return torch.from_numpy(scene.green_screen(rgb.cpu().numpy(), segmentation[..., 0].cpu().numpy(),
                                                   self._keep_ids, self._overlay))

    def render_rgb_array(self, camera_name: str | None = None) -> torch.Tensor:
        """The overhead frame as the policy sees it, green-screened: uint8 (1, 512, 640, 3); what ManiSkill's
        ``RecordEpisode`` records by default (no human render camera: a person looks where the policy looks)."""
        return self.overhead_frame()[0]

    def overhead_frame(self) -> tuple[torch.Tensor, np.ndarray]:
        """The green-screened overhead frame (uint8 (1, 512, 640, 3)) and where it shows the robot or an object
        (bool (512, 640): the pixels the green screen keeps), rendered from the current state."""
        self.scene.update_render(update_sensors=True, update_human_render_cameras=False)
        camera = self.scene.sensors[CAMERA_UID]
        camera.capture()
        images = camera.get_obs(rgb=True, depth=False, position=False, segmentation=True)
        kept = np.isin(images["segmentation"][0, ..., 0].cpu().numpy(), self._keep_ids)
        return self._green_screen(images["rgb"], images["segmentation"]), kept

    @property
    def overlay(self) -> np.ndarray | None:
        """The real photo that replaces table and floor (uint8 (512, 640, 3)), or None without a green screen."""
        return self._overlay

    # ------------------------------------------------------------------ conveniences
    @property
    def episode(self) -> EpisodeSpec:
        return self._episode

    def get_language_instruction(self) -> str:
        return catalogue.prompt_for(self._episode.target.object_id)

    def target_pixel_count(self, obs) -> int:
        """Pixels of the overhead image that show the target (from the segmentation)."""
        seg = obs["sensor_data"][CAMERA_UID]["segmentation"][0, ..., 0].cpu().numpy()
        return int(np.isin(seg, np.ravel(self.target.per_scene_id.cpu().numpy())).sum())

    def scene_geometry(self) -> SceneGeometry:
        """Where the camera, the gripper (now: the episode start, after a reset) and the table top are, for the
        distractor layout sampler (world frame)."""
        camera = self.scene.sensors[CAMERA_UID].camera.global_pose.sp
        return SceneGeometry(camera_xy=np.asarray(camera.p[:2], dtype=np.float64),
                             gripper_start_xy=np.asarray(self.agent.tcp.pose.sp.p[:2], dtype=np.float64),
                             table_xy=scene.TABLE_TOP_XY)

    def actor_pose(self, name: str) -> np.ndarray:
        """Current pose [x, y, z, qw, qx, qy, qz] of the target or a distractor, by actor name."""
        for actor in [self.target] + self.distractor_actors:
            if actor.name == name:
                return _pose7(actor.pose.sp)
        raise KeyError(name)

    def overhead_rgb(self, obs) -> np.ndarray:
        """The policy's image from an observation: uint8 (512, 640, 3)."""
        return obs["sensor_data"][CAMERA_UID]["rgb"][0].cpu().numpy()


from .registration import register_maniskill  # noqa: E402

register_maniskill(PickEnv)
