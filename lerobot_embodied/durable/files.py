"""Atomic file writes: a crash mid-write leaves the previous file whole, never a torn one.

:func:`atomic_write` is the suite's one atomic-write function: the new content goes to a hidden sibling
(``.<name>.<random>.tmp``, or a name the caller picks in its own staging folder), is fsynced, and is renamed over
the target in one ``os.replace``. :func:`atomic_write_text` and :func:`atomic_write_json` are its two common uses.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def atomic_write(path: str | Path, write: Callable[[Path], object], *, tmp: str | Path | None = None) -> Path:
    """Make ``path`` hold what ``write(tmp_path)`` writes to ``tmp_path``, all at once; returns ``path``.

    Args:
        path: the target file (its parent is created).
        write: writes the complete new content to the path it is given (e.g. ``lambda p: fig.savefig(p, ...)``).
        tmp: where to write first (same filesystem as ``path``; e.g. inside a push's staging folder, which the
            cleanup of killed runs removes). Default: a fresh hidden sibling ``.<name>.<random>.tmp``.

    The temporary file is fsynced before the rename and removed if ``write`` raises.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if tmp is None:
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        tmp = name
    tmp = Path(tmp)
    try:
        write(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_write`); returns ``path``."""
    return atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def finite(obj):
    """``obj`` with every non-finite float (NaN, inf) replaced by None, so it is valid JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj


def atomic_write_json(path: str | Path, obj, *, indent: int | None = 2) -> Path:
    """Write ``obj`` to ``path`` atomically as strict JSON (non-finite numbers as null); returns ``path``."""
    return atomic_write_text(path, json.dumps(finite(obj), indent=indent, allow_nan=False))
