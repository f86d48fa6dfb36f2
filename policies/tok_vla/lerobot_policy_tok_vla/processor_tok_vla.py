"""Pre/post-processing pipelines of `tok_vla` (LeRobot's own rename / batch / device / normalizer steps).

Prompt building, image preprocessing and tokenization happen inside the policy with the VLM's own processor
(saved with the checkpoint), so the pipelines need no custom steps and reload through LeRobot's step registry.
"""

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from .configuration_tok_vla import TokVLAConfig


def make_tok_vla_pre_post_processors(
    config: TokVLAConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Build the (preprocessor, postprocessor) pair.

    Preprocessor: rename -> add batch dim -> device -> normalize (state MIN_MAX to [-1, 1]; images and `action`
    identity: the VLM processor normalizes images and the action tokenizer works in the action's units).
    Postprocessor: `action` (B, A) or (B, H, A) -> cpu.

    Args:
        config: the policy config (features, normalization mapping, device).
        dataset_stats: {feature key: {"min"/"max"/"mean"/"std": tensor}}, e.g. `dataset.meta.stats`.
    """
    return make_default_pre_post_processors(config, dataset_stats)
