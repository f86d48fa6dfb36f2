"""Output folders the suite may replace: ``overwrite=true`` deletes only what the suite itself wrote.

Two kinds of output are recognised:

* ``"dataset"``: a LeRobotDataset, recognised by its ``meta/info.json`` (JSON with ``codebase_version`` and
  ``features``) and nothing at its top level but LeRobot's own folders (``meta``, ``data``, ``videos``, ``images``);
* ``"run"``: a run folder (``lerobot demo out=...``) holding the marker file :data:`RUN_MARKER`, which
  :func:`mark_run` writes as soon as the folder is created.

Anything else (a user's folder, a file, a symlink, a dataset with foreign files beside it) is refused with a
one-line :class:`~lerobot_embodied.args.CliError` naming the path and the reason. An empty folder is always
replaceable (nothing is lost). Removal renames the folder to a hidden sibling first, so it disappears at once and a
crash mid-delete leaves only ``.<name>.trash-*`` behind, never a half-deleted output under the user's name.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path

from lerobot_embodied_eval.outdir import RUN_MARKER, claim, refusal, why_not_writable

from lerobot_embodied.args import CliError

__all__ = [
    "RUN_MARKER",
    "check_output_folder",
    "check_replaceable",
    "claim",
    "mark_run",
    "safe_remove_output",
]
#: What a LeRobotDataset holds at its top level.
DATASET_ENTRIES = frozenset({"meta", "data", "videos", "images"})
KINDS = ("dataset", "run")


def is_dataset(path: str | Path) -> bool:
    """Whether ``path`` is a folder with a readable LeRobotDataset ``meta/info.json``."""
    info = Path(path) / "meta" / "info.json"
    try:
        data = json.loads(info.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and "codebase_version" in data and "features" in data


def why_not_replaceable(path: str | Path, kind: str) -> str | None:
    """The reason ``path`` must not be deleted as an output of ``kind`` (``"dataset"`` or ``"run"``), or None.

    None means: absent, an empty folder, or an output the suite wrote (see the module docstring).
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}.")
    path = Path(path)
    if path.is_symlink():
        return "it is a symlink (the suite replaces only real folders it wrote)"
    if not path.exists():
        return None
    if not path.is_dir():
        return "it is a file, not an output folder"
    entries = {p.name for p in path.iterdir()}
    if not entries:
        return None
    if kind == "dataset":
        if not is_dataset(path):
            return "it is not a LeRobotDataset (no readable meta/info.json)"
        foreign = sorted(entries - DATASET_ENTRIES)
        if foreign:
            return f"it holds files that are not part of the dataset ({', '.join(foreign[:3])})"
        return None
    if RUN_MARKER not in entries:
        return f"it was not written by the suite (no {RUN_MARKER} marker)"
    return None


def check_replaceable(path: str | Path, kind: str, *, option: str = "overwrite=true") -> None:
    """Raise a one-line :class:`CliError` unless ``path`` may be replaced (see :func:`why_not_replaceable`)."""
    reason = why_not_replaceable(path, kind)
    if reason is not None:
        raise CliError(
            f"refusing to overwrite {str(path)!r}: {reason}; {option} replaces only a {kind} the suite wrote. "
            f"Choose another output folder, or move that one away yourself."
        )


def check_output_folder(
    path: str | Path, command: str, *, hint: str = "out=NEW_DIR", ignore: frozenset[str] = frozenset()
) -> None:
    """The suite's one rule for a command's output folder, as a one-line :class:`CliError`.

    ``command`` may write into ``path`` when it is missing, empty, or carries the :data:`RUN_MARKER` of the same
    command (:func:`lerobot_embodied_eval.outdir.why_not_writable`: the rule lives at the bottom of the suite, in
    the statistics package, so ``lerobot stats report`` applies it without importing the front door). Call it
    before any work, and :func:`claim` once the command's inputs are known to be good (a failed start never claims
    a folder).
    """
    reason = why_not_writable(path, command, ignore=ignore)
    if reason is not None:
        raise CliError(refusal(path, command, reason, hint=hint))


def safe_remove_output(path: str | Path, kind: str) -> None:
    """Delete the output folder ``path`` of ``kind`` after :func:`check_replaceable`; absent is a no-op.

    The folder is renamed to a hidden sibling (``.<name>.trash-<id>``) first, then removed.
    """
    path = Path(path)
    check_replaceable(path, kind)
    if not path.exists():
        return
    trash = path.parent / f".{path.name}.trash-{uuid.uuid4().hex[:8]}"
    os.replace(path, trash)
    shutil.rmtree(trash, ignore_errors=True)


def mark_run(path: str | Path, command: str) -> None:
    """Create the run folder ``path`` (if needed) and write its :data:`RUN_MARKER` (atomically; :func:`claim`)."""
    claim(path, command)
