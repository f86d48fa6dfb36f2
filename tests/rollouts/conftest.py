"""Fixtures of the rollout-backend tests."""

import pytest
from lerobot_env_embodied import FetchEnv
from rollout_helpers import save_tiny_rh_diffusion


@pytest.fixture(scope="session")
def reach_checkpoint(tmp_path_factory):
    """A tiny untrained rh_diffusion for FetchReach-v4 (a few ms per plan)."""
    out = tmp_path_factory.mktemp("rollouts_rh") / "pretrained_model"
    return save_tiny_rh_diffusion(out, FetchEnv(task="FetchReach-v4"))
