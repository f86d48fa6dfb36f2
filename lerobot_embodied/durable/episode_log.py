"""The append-only episode log of a resumable run (``lerobot eval backend=...``, ``lerobot compare``).

A run folder holds an identity file (what is being run: ``eval_config.json``, ``compare_config.json``) and
``episodes.jsonl``, one JSON record per finished episode, appended and fsynced as each arrives. A rerun into the
same folder checks the identity first (a different run is refused), drops a torn last line (a write the crash
interrupted) and skips the episodes already recorded.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path

from .files import atomic_write_json, atomic_write_text


def read_log(path: str | Path) -> list[dict]:
    """The records of the JSON-lines file ``path`` (empty when absent); a torn last line is dropped."""
    path = Path(path)
    if not path.exists():
        return []
    records = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                records.append(json.loads(line))
            except json.JSONDecodeError:
                break
    return records


class EpisodeLog:
    """``folder/<log_name>`` with its identity file ``folder/<identity_name>``.

    Use: :meth:`check_identity` (refuse another run), :meth:`repair` (the records so far, torn line gone),
    :meth:`claim` (write the identity once the run is known to start), then ``with log.appender() as append:``.
    """

    def __init__(
        self,
        folder: str | Path,
        identity_name: str,
        log_name: str = "episodes.jsonl",
        *,
        command: str | None = None,
    ):
        self.folder = Path(folder)
        self.identity_path = self.folder / identity_name
        self.path = self.folder / log_name
        self.command = (
            command  # the command whose run marker :meth:`claim` writes (see outputs.check_output_folder)
        )

    def recorded_identity(self) -> dict | None:
        """The identity file's JSON object, or None when the folder holds none yet."""
        return json.loads(self.identity_path.read_text()) if self.identity_path.exists() else None

    def check_identity(self, refuse: Callable[[dict], Exception | None]) -> dict | None:
        """Raise ``refuse(recorded)`` when it returns an error for the recorded identity; returns the recorded one."""
        recorded = self.recorded_identity()
        if recorded is not None:
            error = refuse(recorded)
            if error is not None:
                raise error
        return recorded

    def claim(self, identity: dict) -> None:
        """Write the identity file (atomically) unless it exists, after the folder's run marker for ``command``."""
        if self.command is not None:
            from .outputs import claim

            claim(self.folder, self.command)
        if not self.identity_path.exists():
            atomic_write_json(self.identity_path, identity)

    def read(self) -> list[dict]:
        """The records so far (:func:`read_log`)."""
        return read_log(self.path)

    def repair(self) -> list[dict]:
        """The records so far; a torn last line is removed from the file so that appends start on a fresh line."""
        records = self.read()
        if self.path.exists():
            clean = "".join(json.dumps(r) + "\n" for r in records)
            if self.path.read_text() != clean:
                atomic_write_text(self.path, clean)
        return records

    def appender(self) -> _Appender:
        """A context manager whose value appends one record durably (written, flushed, fsynced) per call."""
        return _Appender(self.path)


class _Appender:
    def __init__(self, path: Path):
        self.path = path
        self._f = None

    def __enter__(self) -> Callable[[dict], None]:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "a")
        return self.append

    def append(self, record: dict) -> None:
        self._f.write(json.dumps(record) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def __exit__(self, *exc) -> None:
        self._f.close()
