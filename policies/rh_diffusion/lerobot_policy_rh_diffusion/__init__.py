"""Receding-horizon diffusion policy for LeRobot (`--policy.type=rh_diffusion`).

Importing the package registers the config type; the modeling module is imported lazily by LeRobot's
factory (`lerobot.policies.factory.get_policy_class`). The processors use only LeRobot's registered steps.
"""

from .configuration_rh_diffusion import RhDiffusionConfig
from .processor_rh_diffusion import make_rh_diffusion_pre_post_processors

__all__ = ["RhDiffusionConfig", "make_rh_diffusion_pre_post_processors"]
