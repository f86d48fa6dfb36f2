"""``lerobot record-demos env=fetch env.task=FetchPush-v4 episodes=100 repo_id=local/fetch_push root=DIR``: roll out a
task's scripted expert into a LeRobotDataset (:func:`lerobot_embodied.record.record_demos`)."""

from __future__ import annotations

import logging
import sys

from lerobot_embodied.args import CliError, flag_value, translate_args
from lerobot_embodied.record import RecordDemosConfig, record_demos


def record_demos_config(tokens: list[str]) -> RecordDemosConfig:
    """Parse ``record-demos`` tokens (``obs_type=X`` is a shortcut for ``env.obs_type=X``)."""
    from lerobot_embodied.args import parse_flags
    from lerobot_embodied.plugins import register_plugins, validate_choice, validate_env_task

    tokens = [f"env.obs_type={t.split('=', 1)[1]}" if t.startswith("obs_type=") else t for t in tokens]
    flags = translate_args(tokens)
    register_plugins()
    env_type = flag_value(flags, "env.type")
    if env_type is None and not any(f in ("-h", "--help") for f in flags):
        raise CliError("record-demos needs env=<type>, e.g. env=fetch env.task=FetchPush-v4.")
    if env_type is not None:
        validate_choice("env", env_type)
        task = flag_value(flags, "env.task")
        if task is not None:
            validate_env_task(env_type, task)
    return parse_flags(RecordDemosConfig, flags, command="record-demos")


def main(tokens: list[str]) -> int:
    """Entry point of ``lerobot record-demos``; prints where the dataset went and the expert's success rate."""
    logging.getLogger("lerobot").setLevel(logging.WARNING)
    try:
        cfg = record_demos_config(tokens)
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else 0
    root, summary = record_demos(cfg)
    print(
        f"Recorded {summary['episodes']} episodes ({summary['frames']} frames) of {cfg.env.type}/{cfg.env.task} "
        f"into {root} (repo_id {cfg.repo_id}); expert success rate "
        f"{sum(summary['successes'])}/{summary['episodes']} = {summary['expert_success_rate']:.3f}",
        file=sys.stdout,
    )
    return 0
