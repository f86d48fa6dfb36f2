"""The ``dagger`` policy type (`--policy.type=dagger --policy.learner.type=<type>`): a learner and its DAgger settings.

Importing the package registers the ``dagger`` config type; the modeling module is imported lazily by LeRobot's
factory. The round loop that trains it (`lerobot dagger ...`) is orchestration and lives in the front door,
:mod:`lerobot_embodied.dagger`.
"""

from .configuration_dagger import DaggerConfig
from .processor_dagger import make_dagger_pre_post_processors

__all__ = ["DaggerConfig", "make_dagger_pre_post_processors"]
