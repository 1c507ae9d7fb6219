"""Camera-motion policies: the ``CameraMotionPolicy`` protocol, LIME and the baselines.

``make_policy(name, **config)`` builds any registered policy (``lime``, ``random``, ``explorer``,
``oracle``); ``policy.propose(obs, intent, n_samples, rng)`` returns a :class:`Proposal`.
Importing this package does not import torch; the LIME model loads it when built.
"""

from lime_sim.policy import baselines, lime, scan_baselines  # noqa: F401  (registers the built-in policies)
from lime_sim.policy.base import (
    MAX_INTENT_CHARS,
    POLICIES,
    CameraMotionPolicy,
    PolicyConfig,
    Proposal,
    check_request,
    make_policy,
    policy_names,
)
from lime_sim.policy.lime import DEFAULT_CHECKPOINT, LimePolicy, LimePolicyConfig, MissingCheckpointError

__all__ = [
    "DEFAULT_CHECKPOINT",
    "MAX_INTENT_CHARS",
    "POLICIES",
    "CameraMotionPolicy",
    "LimePolicy",
    "LimePolicyConfig",
    "MissingCheckpointError",
    "PolicyConfig",
    "Proposal",
    "check_request",
    "make_policy",
    "policy_names",
]
