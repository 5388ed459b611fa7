"""The oracle's choice among candidate grasps, measuring gaps lazily, against measuring every one (pure numpy)."""

import numpy as np
import pytest

from ood_bench.policies.oracle.grasp_options import GraspOptions


def make(rng, n, gaps, calls):
    def measure(rotation, shift):
        calls.append(int(rotation[0, 0]))
        return gaps[int(rotation[0, 0])]

    rotation = np.zeros((n, 3, 3))
    rotation[:, 0, 0] = np.arange(n)  # each candidate's index, for the measure to read
    cost = rng.choice([0.0, 0.1, 0.2, 0.3], n)  # many ties
    width = rng.choice([0.03, 0.032, 0.05, 0.06], n)
    return GraspOptions(yaw=np.zeros(n), rotation=rotation, shift=np.zeros(n), cost=cost, width=width,
                        measure=measure, max_grasp_width=0.11, width_tie=0.004, width_cost_per_m=20.0)


def eager_choice(options: GraspOptions, gaps: np.ndarray, clearances):
    """The rule with every gap known: the cheapest (first of equal) in the pool of each clearance in turn."""
    for needed in clearances:
        for allowed in (options.narrow, options.graspable):
            pool = allowed & (gaps >= needed)
            if pool.any():
                return int(np.argmin(np.where(pool, options.cost, np.inf)))
    return None


@pytest.mark.parametrize("seed", range(50))
def test_the_lazy_choice_is_the_eager_one(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    gaps = rng.choice([-0.02, 0.0, 0.01, 0.02, 0.03, np.inf], n)
    calls = []
    options = make(rng, n, gaps, calls)
    clearances = [0.03, 0.015, 0.008]
    assert options.choose(clearances) == eager_choice(options, gaps, clearances)
    assert len(calls) == len(set(calls)) <= n  # each candidate measured once at most
    assert options.roomiest() == int(np.argmax(np.where(options.graspable, gaps - 1e-3 * options.cost, -np.inf)))


def test_a_roomy_cheapest_candidate_is_the_only_one_measured():
    calls = []
    options = make(np.random.default_rng(0), 30, np.full(30, np.inf), calls)
    k = options.choose([0.03])
    assert calls == [k]


def test_extended_keeps_measured_gaps_and_each_sets_ranks():
    rng = np.random.default_rng(1)
    calls = []
    gaps = np.r_[np.full(10, -0.01), np.full(10, 0.05)]
    first, more = make(rng, 10, gaps, calls), make(rng, 10, gaps, calls)
    more.rotation[:, 0, 0] += 10
    assert first.choose([0.03]) is None
    measured = sorted(calls)
    both = first.extended(more)
    k = both.choose([0.03])
    assert k >= 10 and sorted(calls) == sorted(measured + [k])  # the first set's gaps were not measured again
    assert np.array_equal(both.narrow, np.r_[first.narrow, more.narrow])
