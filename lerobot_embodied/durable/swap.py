"""Replacing a whole folder at once: a complete new copy is built beside it and swapped in.

Used by ``lerobot record-demos overwrite=true``, DAgger's aggregate dataset (every write session) and DAgger's
round checkpoints. :func:`swap_in` exchanges the two folders in one ``renameat2(RENAME_EXCHANGE)`` (Linux), or
renames the old one aside first where the filesystem lacks it; either way the target name always holds a complete
folder, the old one or the new one.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def exchange_dirs(a: Path, b: Path) -> bool:
    """Atomically swap two directories (Linux ``renameat2(RENAME_EXCHANGE)``); False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    ret = fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    return ret == 0


def swap_in(ready: Path, target: Path, *, old: Path, on_swapped: Callable[[], None] | None = None) -> None:
    """Make the complete folder ``ready`` the folder at ``target``; the previous ``target`` is removed.

    Args:
        ready: the new folder, beside ``target`` (same filesystem).
        target: the folder to replace (absent: ``ready`` is renamed to it).
        old: where the previous ``target`` goes when the filesystem cannot exchange (a hidden sibling name that the
            cleanup of killed runs recognises).
        on_swapped: called once ``target`` is the new folder and the old one is not yet removed (crash tests).
    """
    if not target.exists():
        os.replace(ready, target)
        return
    if exchange_dirs(ready, target):  # ready now holds the previous folder
        old = ready
    else:
        os.replace(target, old)
        os.replace(ready, target)
    if on_swapped is not None:
        on_swapped()
    shutil.rmtree(old, ignore_errors=True)
