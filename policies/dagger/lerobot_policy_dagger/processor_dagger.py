"""Processors of ``dagger``: exactly the learner's (built by LeRobot's factory for the learner's type)."""

from __future__ import annotations

from typing import Any

from .configuration_dagger import DaggerConfig


def make_dagger_pre_post_processors(
    config: DaggerConfig, dataset_stats: dict | None = None, dataset_meta: Any | None = None
):
    """The learner's pre/post-processor pipelines (same steps, same saved names)."""
    from lerobot.policies.factory import make_pre_post_processors

    config.sync_learner()
    return make_pre_post_processors(config.learner, dataset_stats=dataset_stats, dataset_meta=dataset_meta)
