"""Durable I/O: how the suite writes so that a crash mid-write leaves the previous state loadable.

* :mod:`.files`: :func:`atomic_write` (the one atomic-write function), :func:`atomic_write_text`,
  :func:`atomic_write_json` (strict JSON: non-finite numbers as null).
* :mod:`.episode_log`: :class:`EpisodeLog`, the append-only ``episodes.jsonl`` of a resumable run (fsynced
  appends, torn-line repair, the identity check of a rerun), and :func:`read_log`.
* :mod:`.swap`: :func:`swap_in`, replacing a whole folder by a complete copy built beside it.
* :mod:`.outputs`: the output-folder rules: which folders a command may write into (:func:`check_output_folder`:
  missing, empty, or carrying the same command's run marker; the marker written by :func:`claim`; the rule itself is
  ``lerobot_embodied_eval.outdir``'s, stdlib only, so ``lerobot stats report`` applies it too) and which it may
  replace (:func:`why_not_replaceable`, :func:`check_replaceable`, :func:`safe_remove_output`, :func:`mark_run`).
* :mod:`.leftovers`: the hidden work folders a killed run leaves, and their cleanup.
* :mod:`.pause`: :func:`pause_point`, the hook crash tests stop a process with.
"""

from .episode_log import EpisodeLog, read_log
from .files import atomic_write, atomic_write_json, atomic_write_text, finite
from .leftovers import abandoned, live_writers, remove_abandoned, work_name
from .outputs import (
    RUN_MARKER,
    check_output_folder,
    check_replaceable,
    claim,
    is_dataset,
    mark_run,
    safe_remove_output,
    why_not_replaceable,
)
from .pause import DAGGER_PAUSE_ENV, HUB_PAUSE_ENV, pause_point
from .swap import exchange_dirs, swap_in

__all__ = [
    "DAGGER_PAUSE_ENV",
    "HUB_PAUSE_ENV",
    "RUN_MARKER",
    "EpisodeLog",
    "abandoned",
    "atomic_write",
    "atomic_write_json",
    "atomic_write_text",
    "check_output_folder",
    "check_replaceable",
    "claim",
    "exchange_dirs",
    "finite",
    "is_dataset",
    "live_writers",
    "mark_run",
    "pause_point",
    "read_log",
    "remove_abandoned",
    "safe_remove_output",
    "swap_in",
    "why_not_replaceable",
    "work_name",
]
