"""ood-bench: SIMPLER's Google-robot pick-coke-can visual-matching scene on ManiSkill3, with ReVLA's
out-of-domain YCB targets, policy adapters, a rollout runner and the paper's tables.

Importing the package registers its environment ids with gymnasium (``gym.make("ood_bench:<id>")`` or,
after ``import ood_bench``, ``gym.make("<id>")``) using string entry points, so it stays light: no
simulator is imported until an environment is made, and ``import ood_bench.policies`` works in a
policy-only environment without sapien or mani-skill. Importing ``ood_bench.sim.env`` also registers the ids
in ManiSkill's own registry (``mani_skill.utils.registration.REGISTERED_ENVS``).
"""

__version__ = "0.1.0"

from .sim.registration import ENV_IDS, register_gymnasium  # noqa: E402

register_gymnasium()

__all__ = ["ENV_IDS", "__version__"]
