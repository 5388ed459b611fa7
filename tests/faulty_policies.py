"""Policies that misbehave on purpose, for the runner's failure-isolation tests."""

import numpy as np

from ood_bench.policies.base import Policy


class _Faulty(Policy):
    fail_at_step = 2

    def reset(self, instruction):
        self.step = 0

    def act(self, observation):
        self.step += 1
        if self.step > self.fail_at_step:
            return self.bad()
        return np.zeros(7)


class RaisingPolicy(_Faulty):
    def bad(self):
        raise RuntimeError("model exploded")


class NaNPolicy(_Faulty):
    def bad(self):
        return np.full(7, np.nan)


class WrongShapePolicy(_Faulty):
    def bad(self):
        return np.zeros(6)
