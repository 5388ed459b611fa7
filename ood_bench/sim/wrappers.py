"""Wrappers that Gymnasium can re-make from an env's spec (``gym.make(env.spec)``), as its checker and vector
envs do: ManiSkill's own record no constructor arguments, so a spec with them cannot be re-made.

``TimeLimit`` truncates as ManiSkill's ``TimeLimitWrapper`` does (``truncated``: a bool tensor, one per sub-scene)
and is what the registered env ids apply; ``CPUGymWrapper`` is ManiSkill's numpy, unbatched view of one env.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from gymnasium.utils import RecordConstructorArgs
from mani_skill.utils.wrappers import CPUGymWrapper as ManiSkillCPUGymWrapper


class TimeLimit(gym.Wrapper, RecordConstructorArgs):
    """Truncate after ``max_episode_steps`` control steps (the env's ``elapsed_steps``)."""

    def __init__(self, env: gym.Env, max_episode_steps: int):
        # gym.make puts Gymnasium's own TimeLimit (unbatched) right below for the spec's max_episode_steps, or for
        # gym.make(..., max_episode_steps=N): this one replaces it and keeps its limit
        if isinstance(env, gym.wrappers.TimeLimit):
            max_episode_steps = env._max_episode_steps
            env = env.env
        RecordConstructorArgs.__init__(self, max_episode_steps=max_episode_steps)
        gym.Wrapper.__init__(self, env)
        self.max_episode_steps = int(max_episode_steps)

    @property
    def spec(self):
        spec = super().spec
        if spec is not None:
            spec.max_episode_steps = self.max_episode_steps
        return spec

    def step(self, action):
        observation, reward, terminated, _, info = self.env.step(action)
        base = self.env.unwrapped
        truncated = torch.as_tensor(base.elapsed_steps >= self.max_episode_steps, device=base.device).reshape(-1)
        return observation, reward, terminated, truncated, info


class CPUGymWrapper(ManiSkillCPUGymWrapper, RecordConstructorArgs):
    """ManiSkill's ``CPUGymWrapper`` (numpy observations, one env, no batch dimension), re-makeable from its spec."""

    def __init__(self, env: gym.Env, ignore_terminations: bool = False, record_metrics: bool = False):
        RecordConstructorArgs.__init__(self, ignore_terminations=ignore_terminations, record_metrics=record_metrics)
        ManiSkillCPUGymWrapper.__init__(self, env, ignore_terminations=ignore_terminations, record_metrics=record_metrics)
