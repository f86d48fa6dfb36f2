"""Leftovers of killed runs: the hidden work folders a push or a recording renames into place when it completes.

A write that the suite makes crash-safe goes to a hidden sibling first (``.staging-<pid>-*`` in a Hub repo folder,
``.<root>.partial-<pid>-*`` / ``.<root>.old-<pid>-*`` beside a dataset) and is renamed when complete. A killed
process leaves that folder behind; the next run of the same command (or ``lerobot hub gc``) removes it.

Only folders the suite itself named so are touched, and only when their writer is gone: the process id in the name
is not alive, or (names written before the id was part of them) the folder is older than the current process.
"""

from __future__ import annotations

import os
import re
import shutil
import time
from pathlib import Path

#: When this process (near enough: this module's import) started; older leftovers cannot be its own.
PROCESS_START = time.time()

_PID_RE = re.compile(r"^(?P<pid>\d+)-")


def work_name(kind: str) -> str:
    """The prefix of a hidden work folder of ``kind`` (``staging``, ``partial``, ``old``) written by this process."""
    return f"{kind}-{os.getpid()}-"


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def abandoned(path: Path, tail: str) -> bool:
    """Whether the work folder ``path`` (``tail``: its name after the ``<kind>-`` prefix) has no live writer."""
    m = _PID_RE.match(tail)
    if m is not None:
        return not _alive(int(m["pid"]))
    try:
        return path.lstat().st_mtime < PROCESS_START
    except FileNotFoundError:
        return False


def remove_abandoned(folder: Path, prefix: str) -> list[Path]:
    """Delete every entry of ``folder`` named ``<prefix><tail>`` with no live writer; returns what was removed.

    Args:
        folder: the folder holding the work folders (a Hub repo folder, a dataset root's parent).
        prefix: the name up to the writer's id, e.g. ``".staging-"`` or ``".demos.partial-"``.
    """
    removed = []
    if not folder.is_dir():
        return removed
    for entry in sorted(folder.iterdir()):
        if not entry.name.startswith(prefix) or entry.is_symlink():
            continue
        if abandoned(entry, entry.name[len(prefix) :]):
            if entry.is_dir():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
            removed.append(entry)
    return removed


def live_writers(folder: Path, prefix: str) -> bool:
    """Whether some entry ``<prefix>*`` of ``folder`` still has a live writer (a push in flight)."""
    if not folder.is_dir():
        return False
    return any(
        e.name.startswith(prefix) and not abandoned(e, e.name[len(prefix) :]) for e in folder.iterdir()
    )
