"""The DAgger loop around any LeRobot policy (`lerobot dagger ...`): rollouts, the expert's labels, aggregation into a
LeRobotDataset with provenance, retraining through LeRobot's loop, per-round statistics.

The ``dagger`` *policy* (``--policy.type=dagger``: a learner plus the DAgger run's settings) lives in the plugin
distribution ``lerobot_policy_dagger`` (configuration_/modeling_/processor_dagger.py); everything that runs a round
is orchestration and lives here, in the front door, so the plugin never imports ``lerobot_embodied``.
"""

from .mixing import ExpertError, mix_actions
from .schedules import BetaSchedule, ScheduleError, parse_schedule

__all__ = ["BetaSchedule", "ExpertError", "ScheduleError", "mix_actions", "parse_schedule"]
