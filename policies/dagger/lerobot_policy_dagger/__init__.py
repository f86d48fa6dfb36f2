"""DAgger around any LeRobot policy (`--policy.type=dagger --policy.learner.type=<type>`, `lerobot dagger ...`).

Importing the package registers the ``dagger`` config type; the modeling module is imported lazily by LeRobot's
factory, and the round loop (:mod:`lerobot_policy_dagger.loop`) only when used.
"""

from .configuration_dagger import DaggerConfig
from .mixing import ExpertError, mix_actions
from .processor_dagger import make_dagger_pre_post_processors
from .schedules import BetaSchedule, ScheduleError, parse_schedule

__all__ = [
    "BetaSchedule",
    "DaggerConfig",
    "ExpertError",
    "ScheduleError",
    "make_dagger_pre_post_processors",
    "mix_actions",
    "parse_schedule",
]
