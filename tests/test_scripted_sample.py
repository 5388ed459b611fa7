"""The scripted oracle solves a sample of episodes (the full figures come from `ood-bench run`, see README)."""

import numpy as np
import pytest

from ood_bench.benchmark import suites
from ood_bench.policies import make_policy
from ood_bench.run.rollout import rollout

pytestmark = pytest.mark.slow
SAMPLE = ["vertical/012", "standing/056", "single/mustard_bottle/004", "distractor/tomato_soup_can/017",
          "distractor/pear/029"]
# distractor episodes the oracle failed before it kept clear of the neighbours: the occluder in the fingers'
# closing path (033), a pear boxed in by three neighbours at 9-11 cm (pear/012: a steeper approach and a
# shifted grasp), a pear beside the gripper's start (pear/017), a far target behind a can on the way (020:
# passing above it at the arm's reach)
NEIGHBOURS = ["distractor/tomato_soup_can/033", "distractor/pear/012", "distractor/pear/017",
              "distractor/tomato_soup_can/020"]


def assert_solved(outcome):
    assert outcome["error"] == ""
    assert outcome["success"], outcome
    # held up for the hold steps, then it predicts termination: the episode ends before the horizon
    assert outcome["grasped"] and outcome["n_lift_significant"] >= 5 and outcome["lifted"] and outcome["steps"] < 80


@pytest.mark.parametrize("episode_id", SAMPLE)
def test_scripted_policy_succeeds(env, episode_id):
    assert_solved(rollout(env, make_policy("scripted"), suites.find_episode(episode_id)))


def test_scripted_policy_without_termination_runs_to_the_horizon_and_still_holds(env):
    policy = make_policy("scripted", terminate_after_hold_steps=None)
    outcome = rollout(env, policy, suites.find_episode("single/pear/004"))
    assert outcome["success"] and outcome["lifted"] and outcome["steps"] == 80 and not policy.should_terminate()


@pytest.mark.parametrize("episode_id", NEIGHBOURS)
def test_scripted_policy_keeps_clear_of_the_distractors(env, episode_id):
    outcome = rollout(env, make_policy("scripted"), suites.find_episode(episode_id))
    assert_solved(outcome)
    for actor in env.distractor_actors:  # none knocked over or pushed aside
        moved = np.linalg.norm(env.actor_pose(actor.name)[:3] - env.settled_poses[actor.name][:3])
        assert moved < 0.01, f"{actor.name} moved {moved:.3f} m"
