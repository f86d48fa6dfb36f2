"""Deterministic MLP behaviour-cloning baseline for LeRobot (`--policy.type=mlp`).

Importing the package registers the config type; the modeling module is imported lazily by LeRobot's
factory (`lerobot.policies.factory.get_policy_class`). The processors use only LeRobot's registered steps.
"""

from .configuration_mlp import MlpConfig
from .processor_mlp import make_mlp_pre_post_processors

__all__ = ["MlpConfig", "make_mlp_pre_post_processors"]
