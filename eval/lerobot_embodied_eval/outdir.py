"""The suite's rule for output folders, stdlib only: a command writes into a missing or empty folder, or into one
that carries the suite's own marker file for the same command; any other folder is the user's and is refused.

This package sits at the bottom of the suite (numpy/scipy, imported by the front door, never importing it), so the
rule lives here and the front door's durable-I/O layer reuses it for every command that writes: ``lerobot stats
report --out`` applies it without the front door, and the LeRobot-specific dataset rule (``meta/info.json``) stays
in the front door. Nothing here deletes anything.

The marker, :data:`RUN_MARKER`, is JSON ``{"command": "<command>"}``, written by :func:`claim` as soon as
the command knows its inputs are good (a failed start never claims a folder).
"""

from __future__ import annotations

import json
from pathlib import Path

#: The marker file an output folder written by the suite carries (JSON: ``{"command": ...}``).
RUN_MARKER = ".lerobot_embodied_run.json"


def marker_command(path: str | Path) -> str | None:
    """The command named by ``path``'s :data:`RUN_MARKER`, or None (no marker, or an unreadable one)."""
    try:
        data = json.loads((Path(path) / RUN_MARKER).read_text())
    except (OSError, ValueError):
        return None
    command = data.get("command") if isinstance(data, dict) else None
    return command if isinstance(command, str) else None


def why_not_writable(path: str | Path, command: str, *, ignore: frozenset[str] = frozenset()) -> str | None:
    """The reason ``command`` must not write into ``path``, or None when it may.

    None means: ``path`` is missing, an empty folder (entries named in ``ignore`` do not count), or a folder whose
    marker names ``command``. Otherwise a short reason naming what is in the way.
    """
    path = Path(path)
    if path.is_symlink():
        return "it is a symlink (the suite writes only into real folders)"
    if not path.exists():
        return None
    if not path.is_dir():
        return "it is a file, not a folder"
    entries = sorted(p.name for p in path.iterdir() if p.name not in ignore)
    if not entries:
        return None
    owner = marker_command(path)
    if owner == command:
        return None
    if owner is not None:
        return f"it holds the output of `lerobot {owner}`, not of `lerobot {command}`"
    shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
    return f"it holds files the suite did not write ({shown}; no {RUN_MARKER} marker)"


def refusal(path: str | Path, command: str, reason: str, *, hint: str = "out=NEW_DIR") -> str:
    """The one-line message refusing ``path`` for ``command`` (``hint``: how to name another folder)."""
    return (
        f"refusing to write into {str(path)!r}: {reason}. `lerobot {command}` writes only into a missing or empty "
        f"folder or one it wrote before; give another folder ({hint}), or move those files away yourself."
    )


def check_writable(
    path: str | Path, command: str, *, hint: str = "out=NEW_DIR", ignore: frozenset[str] = frozenset()
) -> None:
    """Raise ``ValueError`` (one line, see :func:`refusal`) unless ``command`` may write into ``path``."""
    reason = why_not_writable(path, command, ignore=ignore)
    if reason is not None:
        raise ValueError(refusal(path, command, reason, hint=hint))


def claim(path: str | Path, command: str) -> Path:
    """Create ``path`` (parents too) and write its :data:`RUN_MARKER` for ``command``; returns it.

    A plain write, not the front door's atomic one (this package cannot import it, and needs none): a marker torn
    by a crash is unreadable, and an unreadable marker claims nothing, so the folder is refused, never lost.
    """
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    if marker_command(path) != command:
        (path / RUN_MARKER).write_text(json.dumps({"command": command}), encoding="utf-8")
    return path
