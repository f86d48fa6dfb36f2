"""Pre/post-processing pipelines of `mlp` (LeRobot's own rename / batch / device / normalizer steps)."""

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from .configuration_mlp import MlpConfig


def make_mlp_pre_post_processors(
    config: MlpConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Build the (preprocessor, postprocessor) pair.

    Preprocessor: rename -> add batch dim -> device -> normalize (inputs and `action`, per
    `config.normalization_mapping`). Postprocessor: unnormalize `action` (B, A) or (B, H, A) -> cpu.
    No custom steps, so checkpoints reload through LeRobot's step registry alone.

    Args:
        config: the policy config (features, normalization mapping, device).
        dataset_stats: {feature key: {"min"/"max"/"mean"/"std": tensor}}, e.g. `dataset.meta.stats`.
    """
    return make_default_pre_post_processors(config, dataset_stats)
