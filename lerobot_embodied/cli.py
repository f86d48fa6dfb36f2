"""The ``lerobot`` front door: one command with subcommands beside LeRobot's ``lerobot-*`` scripts.

Usage::

    lerobot train policy=act env=fetch dataset.repo_id=local/fetch_push dataset.root=DIR steps=200
    lerobot eval policy.path=OUT/checkpoints/last/pretrained_model env=fetch eval.n_episodes=10
    lerobot record-demos env=fetch env.task=FetchPush-v4 episodes=100 repo_id=local/fetch_push root=DIR
    lerobot info
    lerobot stats ci 42 50 --method wilson
    lerobot compare policy_a=DIR policy_b=DIR env=fetch trials=100

This module holds the usage table and the dispatch; each subcommand is one module of
:mod:`lerobot_embodied.commands` (``lerobot train`` -> ``commands/train.py``, as LeRobot has
``scripts/lerobot_<cmd>.py``), and :mod:`lerobot_embodied.errors` turns a user's mistake into one line.
``key=value`` arguments are translated by :func:`lerobot_embodied.args.translate_args`.
"""

from __future__ import annotations

import importlib
import logging
import sys
from collections.abc import Callable

from lerobot_embodied.args import CliError
from lerobot_embodied.errors import debug_requested, user_error_message

USAGE = """usage: lerobot <command> [key=value ...] [--native-flag=value ...]

commands (--debug, or LEROBOT_EMBODIED_DEBUG=1: a traceback instead of a one-line error):
  train          LeRobot's training loop (lerobot-train); policy=X env=X a.b=c
  eval           LeRobot's evaluation (lerobot-eval) on a registered env; backend=ray workers=N: on Ray
  record-demos   roll out a task's scripted expert into a LeRobotDataset
  info           list the plugin policy and env types with distribution and version
  stats          statistics for success rates: ci, compare, plan, report
  compare        a paired, seeded A/B evaluation of two policies with a report
  push           push a trained policy to the Hub-style local cache (from_pretrained("org/name") offline)
  pull           resolve / copy a pushed policy (--revision R, --to DIR)
  hub            ls [org/name] | rm org/name [--revision R] | verify [org/name] | gc
  tokenizer      action tokenizers: fit | report (uniform, quantile, rvq, fast)
  dagger         DAgger rounds around any LeRobot policy with a scripted expert
  experiment     compounding | multimodality | ensembling | randomization: a report with a plot each
  view           a dataset episode in Rerun: dataset.repo_id=R dataset.root=DIR episode=N save=out.rrd;
                 a saved recording in Rerun's web viewer: rrd=rollout.rrd web=true
  demo           the main job end to end: demos, BC vs DAgger, compare, push, reload, Rerun, report.md

`lerobot <command> --help` shows the options of one command."""


def _lazy(target: str) -> Callable[[list[str]], int]:
    """A subcommand implemented elsewhere as ``module:function(argv) -> int``, imported on use."""

    def run(tokens: list[str]) -> int:
        module, func = target.split(":")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as e:
            raise CliError(
                f"This command needs {module.split('.')[0]!r}, which is not installed ({e})."
            ) from e
        return int(getattr(mod, func)(tokens) or 0)

    return run


COMMANDS: dict[str, Callable[[list[str]], int]] = {
    "train": _lazy("lerobot_embodied.commands.train:main"),
    "eval": _lazy("lerobot_embodied.commands.eval:main"),
    "record-demos": _lazy("lerobot_embodied.commands.record_demos:main"),
    "info": _lazy("lerobot_embodied.commands.info:main"),
    "stats": _lazy("lerobot_embodied_eval.cli:main"),
    "compare": _lazy("lerobot_embodied.commands.compare:main"),
    "push": _lazy("lerobot_embodied.commands.hub:push_main"),
    "pull": _lazy("lerobot_embodied.commands.hub:pull_main"),
    "hub": _lazy("lerobot_embodied.commands.hub:hub_main"),
    "view": _lazy("lerobot_embodied.commands.view:main"),
    "demo": _lazy("lerobot_embodied.commands.demo:main"),
    "tokenizer": _lazy("lerobot_embodied.commands.tokenizer:main"),
    "dagger": _lazy("lerobot_embodied.commands.dagger:main"),
    "experiment": _lazy("lerobot_embodied.commands.experiment:main"),
}


class VideoBackendNotice(logging.Filter):
    """Collapse LeRobot's torchcodec warnings (a ~30-line FFmpeg loading traceback, repeated for every dataset and
    config built) into one line, said once per process: without FFmpeg, LeRobot decodes video with pyav, and the
    suite's state datasets decode no video at all. A user reads the traceback as a crash."""

    def __init__(self) -> None:
        super().__init__()
        self.said = False

    def filter(self, record: logging.LogRecord) -> bool:
        if "torchcodec" not in str(record.msg):
            return True
        if self.said:
            return False
        self.said = True
        record.msg = (
            "torchcodec cannot load FFmpeg on this machine: LeRobot decodes videos with pyav instead "
            "(state datasets decode none; install FFmpeg 4-8 to use torchcodec)"
        )
        record.args = ()
        return True


def quiet_video_backend_warnings() -> None:
    """Install :class:`VideoBackendNotice` on LeRobot's import-utils logger (idempotent)."""
    logger = logging.getLogger("lerobot.utils.import_utils")
    if not any(isinstance(f, VideoBackendNotice) for f in logger.filters):
        logger.addFilter(VideoBackendNotice())


#: What to do after Ctrl-C, for the commands that resume.
INTERRUPT_HINTS = {
    "train": "; rerun with resume=true to continue from the last checkpoint (save_freq=)",
    "dagger": "; rerun with resume=true to continue from the last completed round",
    "compare": "; rerun the same command to resume (episodes.jsonl keeps the finished episodes)",
    "eval": "; with backend=, rerun the same command to resume (episodes.jsonl keeps the finished episodes)",
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``lerobot`` command; returns the exit status (130 after Ctrl-C)."""
    argv, debug = debug_requested(list(sys.argv[1:] if argv is None else argv))
    quiet_video_backend_warnings()
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(USAGE)
        return 0 if argv else 2
    command, tokens = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"lerobot: unknown command {command!r}. Commands: {', '.join(COMMANDS)}.", file=sys.stderr)
        return 2
    try:
        return COMMANDS[command](tokens)
    except KeyboardInterrupt:  # Ctrl-C: what was written stays (every writer is crash-safe), no traceback
        if debug:
            raise
        print(f"lerobot {command}: interrupted{INTERRUPT_HINTS.get(command, '')}", file=sys.stderr)
        return 130
    except CliError as e:
        if debug:
            raise
        print(f"lerobot {command}: error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # a known mistake is one line (--debug: the traceback); anything else is a bug
        message = None if debug else user_error_message(e, tokens)
        if message is None:
            raise
        print(f"lerobot {command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
