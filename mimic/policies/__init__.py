"""Policies and models: one folder per policy (config, model, training); checkpoints never pickle.

Every policy kind follows the contract of :mod:`mimic.policies.base`; :func:`load_policy` loads any
checkpoint folder by the ``"type"`` in its ``config.json``.
"""

from mimic.policies.registry import POLICY_TYPES, load_policy

__all__ = ["POLICY_TYPES", "load_policy"]
