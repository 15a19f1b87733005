"""Pre/post processors of ``mimic_pilqr``: batch and device only (the controller acts on raw states)."""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

from mimic.policies.lerobot_plugin.configuration_mimic_pilqr import MimicPilqrConfig


def make_mimic_pilqr_pre_post_processors(
    config: MimicPilqrConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    s = make_default_policy_processor_steps(config, dataset_stats)
    return make_policy_processor_pipelines(
        input_steps=[s.rename_observations, s.add_batch_dim, s.to_device], output_steps=[s.to_cpu]
    )
