"""Policies: the protocol, the named-policy registry, and the adapters behind it.

Importing this package needs only numpy and PyYAML: the adapters' frameworks (torch and
transformers, jax and octo, tensorflow), OpenCV/Pillow and the remote client's websockets and
msgpack are imported when a policy that needs them is built.
"""

from .base import Policy, PolicyConnectionError, PolicyError, PolicyTimeout, PolicyUnavailable, UnknownPolicy
from .registry import list_policies, load_policy_config, make_policy, policy_dir

__all__ = [
    "Policy",
    "PolicyConnectionError",
    "PolicyError",
    "PolicyTimeout",
    "PolicyUnavailable",
    "UnknownPolicy",
    "list_policies",
    "load_policy_config",
    "make_policy",
    "policy_dir",
]
