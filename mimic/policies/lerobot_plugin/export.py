"""Write a mimic checkpoint as a LeRobot policy folder (config, weights and processors).

``export_lerobot(SRC, OUT)``: a correspondence checkpoint becomes ``mimic_correspondence``, a PILQR
checkpoint ``mimic_pilqr``; ``OUT`` then loads in ``lerobot-eval --policy.path=OUT`` (with
``--policy.discover_packages_path=mimic.policies.lerobot_plugin``) and in mimic's own commands.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.pretrained import PreTrainedPolicy

from mimic.errors import CheckpointError
from mimic.policies.correspondence.config import N_IN, N_OUT
from mimic.policies.correspondence.policy import CorrespondencePolicy, state_dict_of
from mimic.policies.lerobot_plugin.configuration_mimic_correspondence import MimicCorrespondenceConfig
from mimic.policies.lerobot_plugin.configuration_mimic_pilqr import MimicPilqrConfig
from mimic.policies.lerobot_plugin.modeling_mimic_correspondence import MimicCorrespondencePolicy
from mimic.policies.lerobot_plugin.modeling_mimic_pilqr import MimicPilqrPolicy
from mimic.policies.lerobot_plugin.processor_mimic_correspondence import (
    make_mimic_correspondence_pre_post_processors,
)
from mimic.policies.lerobot_plugin.processor_mimic_pilqr import make_mimic_pilqr_pre_post_processors
from mimic.policies.pilqr.mop import LAYOUT
from mimic.policies.pilqr.policy import PilqrPolicy
from mimic.policies.pilqr.rollout import policy_document, policy_tensors
from mimic.policies.registry import load_policy


def _features(n_in: int, n_out: int) -> tuple[dict[str, PolicyFeature], dict[str, PolicyFeature]]:
    return (
        {"observation.state": PolicyFeature(FeatureType.STATE, (n_in,))},
        {"action": PolicyFeature(FeatureType.ACTION, (n_out,))},
    )


def to_lerobot(src: str | Path) -> PreTrainedPolicy:
    """The LeRobot policy of a mimic correspondence or PILQR checkpoint folder (CPU, eval mode)."""
    policy = load_policy(src, expected=("correspondence", "pilqr"))
    if isinstance(policy, CorrespondencePolicy):
        fields, tensors = state_dict_of(policy.model)
        ins, outs = _features(N_IN, N_OUT)
        cfg = MimicCorrespondenceConfig(
            **fields, arm=policy.arm, input_features=ins, output_features=outs, device="cpu"
        )
        module: PreTrainedPolicy = MimicCorrespondencePolicy(cfg)
    elif isinstance(policy, PilqrPolicy):
        doc = policy_document(policy.mop)
        tensors = policy_tensors(policy.mop)
        ins, outs = _features(LAYOUT.dim, LAYOUT.n_joints)
        pcfg = MimicPilqrConfig(
            horizon=policy.mop.controller.T, mimic_config=json.dumps(doc), input_features=ins, output_features=outs,
            device="cpu",
        )  # fmt: skip
        module = MimicPilqrPolicy(pcfg)
    else:
        raise CheckpointError(f"{src}: no LeRobot policy for type {policy.type!r}")
    state = {k: torch.as_tensor(v).to(module.state_dict()[k].dtype) for k, v in tensors.items()}
    module.load_state_dict(state, strict=True)
    return module.eval()


def export_lerobot(src: str | Path, out: str | Path) -> Path:
    """Write ``to_lerobot(src)`` and its processors into ``out`` (``save_pretrained`` layout)."""
    module = to_lerobot(src)
    out = Path(out)
    module.save_pretrained(out)
    make = (
        make_mimic_correspondence_pre_post_processors
        if isinstance(module, MimicCorrespondencePolicy)
        else make_mimic_pilqr_pre_post_processors
    )
    for pipeline in make(module.config):
        pipeline.save_pretrained(out)
    return out
