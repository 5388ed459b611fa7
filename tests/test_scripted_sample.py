"""The scripted oracle solves a sample of episodes (the full figures come from `ood-bench run`, see README)."""

import pytest

from ood_bench import suites
from ood_bench.policies import make_policy
from ood_bench.rollout import rollout

pytestmark = pytest.mark.slow
SAMPLE = ["vertical/012", "standing/056", "single/mustard_bottle/004", "distractor/tomato_soup_can/017",
          "distractor/pear/029"]


@pytest.mark.parametrize("episode_id", SAMPLE)
def test_scripted_policy_succeeds(env, episode_id):
    outcome = rollout(env, make_policy("scripted"), suites.find_episode(episode_id))
    assert outcome["error"] == ""
    assert outcome["success"], outcome
    assert outcome["grasped"] and outcome["n_lift_significant"] >= 5 and outcome["steps"] == 80
