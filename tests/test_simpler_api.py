"""SimplerEnv's env API over ood-bench's suites (``ood_bench.simpler``): its task names, how a reset's options
choose an episode, and an evaluation loop written for SimplerEnv reaching the outcomes ``ood-bench run`` records.

What the loop test proves: SimplerEnv's loop (tests/simpler_loop.py: the image from
``obs["image"]["overhead_camera"]["rgb"]``, SimplerEnv's concatenation of the action dict, ``terminate_episode``
and the time limit ending the episode), run on ``ood_bench.simpler.make(task)`` with SimplerEnv's reset options
(``init_xy`` with an orientation flag and ``urdf_version``, and ``episode_id``), plays the same episodes (scene,
robot texture, distractors, physics, control, metrics) as ``ood-bench run`` does: the scripted oracle, behind
SimplerEnv's inference interface there, gets the same outcomes, step counts included, on a coke-can, a single and
a distractor episode. The oracle reads the simulator's state (``env.privileged_state()``), not the image, so the
image path is checked for what it hands over (SimplerEnv's uint8 512 x 640 x 3 at every step), not for what a
model would make of it; tests/test_byo_policy.py runs an image-reading class through ``ood-bench run``.
"""

from __future__ import annotations

import numpy as np
import pytest
from cliutil import ood_bench
from runkit import records_of
from simpler_loop import SimplerStyleOracle, simpler_episode

import ood_bench.simpler as simpler_env
from ood_bench.benchmark import suites
from ood_bench.simpler import SimplerTaskError, task

SIMPLER_COKE_CAN_TASKS = ["google_robot_pick_coke_can", "google_robot_pick_horizontal_coke_can",
                          "google_robot_pick_vertical_coke_can", "google_robot_pick_standing_coke_can"]
ROBOT_AT_SIMPLER_START = {"init_xy": np.array([0.35, 0.20]), "init_rot_quat": [0, 0, 0, 1]}


def _xy(episode_id):
    return list(suites.find_episode(episode_id).spec.target.xy)


def test_the_task_names_are_simpler_envs_and_one_per_ood_target_and_suite():
    ood = [f"google_robot_pick_{t}_{s.name}" for s in suites.definitions() if s.table == "II" for t in s.targets]
    assert simpler_env.ENVIRONMENTS == SIMPLER_COKE_CAN_TASKS + ood
    assert len(task("google_robot_pick_coke_can").episodes()) == len(suites.episodes("coke_can"))
    for name in ood:
        assert len(task(name).episodes()) == suites.episodes_per_target(name.rsplit("_", 1)[1])
    listed = ood_bench("list", "tasks")
    assert listed.returncode == 0 and all(f"  {name} " in listed.stdout for name in simpler_env.ENVIRONMENTS)


@pytest.mark.parametrize("name, options, texture, episode_id", [
    ("google_robot_pick_pear_single", {"obj_init_options": {"episode_id": 4}}, "none", "single/pear/004"),
    ("google_robot_pick_coke_can", {"obj_init_options": {"episode_id": 112}}, "none", "vertical/012"),
    ("google_robot_pick_coke_can", {"obj_init_options": {"init_xy": _xy("horizontal/037"), "orientation": "lr_switch"}},
     "recolor_tabletop_visual_matching_1", "horizontal/037"),
    ("google_robot_pick_standing_coke_can", {"obj_init_options": {"init_xy": np.array(_xy("standing/003"))}}, "none",
     "standing/003"),
    ("google_robot_pick_mustard_bottle_distractor", {"obj_init_options": {"init_xy": _xy("distractor/mustard_bottle/030")}},
     "recolor_cabinet_visual_matching_1", "distractor/mustard_bottle/030"),
])
def test_reset_options_choose_the_suites_episode(name, options, texture, episode_id):
    spec, episode, index = task(name).select(options, texture, next_index=0)
    assert episode.id == episode_id and spec == suites.find_episode(episode_id).spec
    assert task(name).episodes()[index] is episode


def test_a_bare_reset_runs_the_next_episode_and_an_off_grid_xy_a_new_one():
    pear = task("google_robot_pick_pear_single")
    assert [pear.select(None, "none", i)[1].id for i in (0, 1, 36)] == ["single/pear/000", "single/pear/001",
                                                                      "single/pear/000"]
    spec, episode, index = pear.select({"obj_init_options": {"init_xy": [-0.3, 0.1]}}, "none", 0)
    assert (episode, index, spec.target.xy, spec.distractors) == (None, None, (-0.3, 0.1), ())
    assert spec.target.quat == suites.find_episode("single/pear/000").spec.target.quat


@pytest.mark.parametrize("name, options, message", [
    ("google_robot_pick_pear_distractor", {"obj_init_options": {"init_xy": [-0.3, 0.1]}}, "layouts exist only"),
    ("google_robot_pick_coke_can", {"obj_init_options": {"init_xy": [-0.3, 0.1]}}, "needs obj_init_options orientation"),
    ("google_robot_pick_horizontal_coke_can", {"obj_init_options": {"init_xy": [-0.3, 0.1], "orientation": "upright"}},
     "lies the can horizontal"),
    ("google_robot_pick_pear_single", {"obj_init_options": {"episode_id": 36}}, "has episodes 0-35"),
    ("google_robot_pick_pear_single", {"obj_init_options": {"init_rot_quat": [1, 0, 0, 0]}}, "init_rot_quat not supported"),
    ("google_robot_pick_pear_single", {"model_id": "apple"}, "model_id not supported"),
])
def test_options_this_benchmark_cannot_honour_are_refused_in_one_line(name, options, message):
    with pytest.raises(SimplerTaskError, match=message) as error:
        task(name).select(options, "none", 0)
    assert "\n" not in str(error.value)


def test_make_refuses_unknown_tasks_and_settings_before_building_anything():
    with pytest.raises(SimplerTaskError, match="unknown task 'google_robot_open_drawer'; known: google_robot_pick_coke_can"):
        simpler_env.make("google_robot_open_drawer")
    with pytest.raises(SimplerTaskError, match="does not take scene_name"):
        simpler_env.make("google_robot_pick_pear_single", scene_name="modern_bedroom")
    with pytest.raises(SimplerTaskError, match="unknown urdf_version 'blue'"):
        simpler_env.make("google_robot_pick_pear_single", urdf_version="blue")


# --- the simulator ----------------------------------------------------------------------------------------

LOOP_EPISODES = [  # (task, its make() kwargs, the reset's obj_init_options, the ood-bench episode they select)
    ("google_robot_pick_coke_can", {}, {"init_xy": _xy("horizontal/012"), "orientation": "lr_switch"}, "horizontal/012"),
    ("google_robot_pick_pear_single", {"urdf_version": ""}, {"init_xy": _xy("single/pear/004")}, "single/pear/004"),
    ("google_robot_pick_tomato_soup_can_distractor", {}, {"episode_id": 17}, "distractor/tomato_soup_can/017"),
]
OUTCOME = ("success", "grasped", "consecutive_grasp", "lifted", "n_lift_significant", "steps")


@pytest.fixture(scope="module")
def run_records(tmp_path_factory):
    results = tmp_path_factory.mktemp("results")
    proc = ood_bench("run", "--suite", "all", "--episodes", *[e for *_, e in LOOP_EPISODES], "--results-dir", results,
                     "--run-name", "oracle", "--quiet")
    assert proc.returncode == 0, proc.stderr
    return {r["episode_id"]: r for r in records_of(results / "oracle")}


@pytest.mark.slow
def test_simpler_envs_loop_reaches_the_outcomes_of_ood_bench_run(run_records):
    assert len(run_records) == 3 and all(r["success"] and not r["error"] for r in run_records.values())
    for name, kwargs, chosen, episode_id in LOOP_EPISODES:
        env = simpler_env.make(name, **kwargs)
        try:
            model = SimplerStyleOracle(env)
            got = simpler_episode(env, model, {"robot_init_options": ROBOT_AT_SIMPLER_START, "obj_init_options": chosen})
            assert got["episode_id"] == episode_id and env.episode == suites.find_episode(episode_id).spec
            assert {k: got[k] for k in OUTCOME} == {k: run_records[episode_id][k] for k in OUTCOME}, episode_id
            assert got["done"] == got["success"]  # SimplerEnv's evaluator scores `done` of the last step
            assert model.images == got["steps"]  # SimplerEnv's image reached the model at every step
        finally:
            env.close()


@pytest.mark.slow
def test_observation_info_and_time_limit_follow_simpler_env():
    env = simpler_env.make("google_robot_pick_pear_single", max_episode_steps=2)
    try:
        obs, info = env.reset()
        assert (info["episode_id"], info["task_episode_id"], info["model_id"]) == ("single/pear/000", 0, "pear")
        assert env.robot_uid == "google_robot_static" and env.get_language_instruction() == "pick pear"
        image = simpler_env.get_image_from_maniskill2_obs_dict(env, obs)
        assert image is obs["image"]["overhead_camera"]["rgb"] and image.dtype == np.uint8 and image.shape == (512, 640, 3)
        assert set(obs["camera_param"]["overhead_camera"]) == {"extrinsic_cv", "cam2world_gl", "intrinsic_cv"}
        assert obs["agent"]["qpos"].ndim == 1 and obs["agent"]["base_pose"].shape == (7,)
        assert obs["extra"]["tcp_pose"].shape == (7,)
        np.testing.assert_allclose(obs["agent"]["base_pose"][:2], ROBOT_AT_SIMPLER_START["init_xy"], atol=1e-6)
        assert env.is_final_subtask() is True
        with pytest.raises(NotImplementedError):
            env.advance_to_next_subtask()
        steps = [env.step(np.zeros(7)) for _ in range(2)]
        assert [truncated for _, _, _, truncated, _ in steps] == [False, True]  # SimplerEnv's TimeLimit
        _, reward, terminated, _, info = steps[-1]
        assert set(info) == {"elapsed_steps", "is_grasped", "consecutive_grasp", "lifted_object",
                             "lifted_object_significantly", "success", "episode_stats"}
        assert list(info["episode_stats"]) == ["n_lift_significant", "consec_grasp", "grasped"]
        assert (info["elapsed_steps"], reward, terminated, info["success"]) == (2, 0.0, False, False)
        assert env.reset()[1]["episode_id"] == "single/pear/001"  # the next bare reset: the next episode
        with pytest.raises(SimplerTaskError, match="robot stands where SIMPLER's visual matching puts it"):
            env.reset(options={"robot_init_options": {"init_xy": [0.30, 0.20]}})
        with pytest.raises(SimplerTaskError, match="7-D action"):
            env.step(np.zeros(6))
    finally:
        env.close()
