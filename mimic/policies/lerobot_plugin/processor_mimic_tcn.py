"""Pre/post processors of ``mimic_tcn``: none (the model converts the frames itself)."""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline
from lerobot.processor.factory import make_policy_processor_pipelines

from mimic.policies.lerobot_plugin.configuration_mimic_tcn import MimicTcnConfig


def make_mimic_tcn_pre_post_processors(
    config: MimicTcnConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    return make_policy_processor_pipelines(input_steps=[], output_steps=[])
