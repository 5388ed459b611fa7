"""Other projects' tooling on the env: Gymnasium's checker through ManiSkill's CPU wrapper, rendering, and
ManiSkill's RecordEpisode with its defaults."""

import gymnasium as gym
import numpy as np
import pytest

pytestmark = pytest.mark.slow


def test_gymnasium_check_env_through_cpu_gym_wrapper():
    from gymnasium.utils.env_checker import check_env

    from ood_bench.sim.wrappers import CPUGymWrapper

    env = CPUGymWrapper(gym.make("ood_bench:OodBench-PickCokeCanHorizontal-v0", obs_mode="state_dict"))
    try:
        # the render check re-makes the env in every declared mode ("human" opens a window: no display here);
        # rendering is checked below. The close check re-makes it from its spec.
        check_env(env, skip_render_check=True)
        env.reset(seed=7)
        first = env.unwrapped.np_random.random()
        env.reset(seed=7)
        assert env.unwrapped.np_random.random() == first
    finally:
        env.close()
        env.close()


def test_an_env_is_remade_from_its_spec_with_its_time_limit():
    env = gym.make("ood_bench:OodBench-PickCokeCanVertical-v0", obs_mode="state_dict", max_episode_steps=2)
    again = gym.make(env.spec)
    try:
        assert again.spec.max_episode_steps == env.spec.max_episode_steps == 2
        assert again.unwrapped.episode.orientation == "vertical"
        again.reset(seed=0)
        assert [bool(again.step(np.zeros(7))[3]) for _ in range(2)] == [False, True]
    finally:
        env.close()
        again.close()


@pytest.mark.parametrize("render_mode", ["rgb_array", "sensors"])
def test_render_modes(render_mode):
    from gymnasium.utils.passive_env_checker import env_render_passive_checker

    env = gym.make("ood_bench:OodBench-PickCokeCanStanding-v0", render_mode=render_mode)
    try:
        obs, _ = env.reset()
        frame = env_render_passive_checker(env)
        assert frame.shape[:2] == (1, 512) and frame.shape[-1] == 3 and str(frame.dtype).endswith("uint8")
        if render_mode == "rgb_array":  # the green-screened frame the policy sees
            np.testing.assert_array_equal(frame[0].numpy(), env.unwrapped.overhead_rgb(obs))
    finally:
        env.close()


def test_record_episode_with_its_defaults(tmp_path):
    from mani_skill.utils.wrappers import RecordEpisode

    env = RecordEpisode(gym.make("ood_bench:OodBench-PickObject-v0", render_mode="rgb_array"), output_dir=str(tmp_path))
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(7))
    env.close()
    videos, trajectories = list(tmp_path.glob("*.mp4")), list(tmp_path.glob("*.h5"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    assert len(trajectories) == 1
