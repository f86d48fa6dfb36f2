"""What makes two runs the same run: the check ``lerobot compare`` and ``lerobot dagger`` make before a resume.

A run records a JSON description of its defining arguments when it starts (``compare_config.json``'s
``identity``, ``rounds.json``'s ``config``); a resume describes itself the same way and continues only when
:func:`differing_keys` finds nothing. Values are compared after a JSON round trip, so a tuple equals the list
it was recorded as.
"""

from __future__ import annotations

import json
from collections.abc import Mapping

_MISSING = object()


def _normalise(obj):
    return json.loads(json.dumps(obj))


def _walk(recorded, current, prefix: str, out: list[tuple[str, object, object]]) -> None:
    if isinstance(recorded, dict) and isinstance(current, dict):
        for key in sorted(set(recorded) | set(current), key=str):
            _walk(recorded.get(key, _MISSING), current.get(key, _MISSING), f"{prefix}{key}.", out)
    elif recorded != current:
        out.append((prefix[:-1], recorded, current))


def differences(recorded: Mapping, current: Mapping) -> list[tuple[str, object, object]]:
    """``(dotted key, recorded value, current value)`` for every leaf that differs, sorted by key.

    Nested mappings are compared key by key (``env_kwargs.task``); a key present on one side only differs (its
    missing value is reported as ``"<absent>"``).
    """
    out: list[tuple[str, object, object]] = []
    _walk(_normalise(dict(recorded)), _normalise(dict(current)), "", out)
    return [(k, "<absent>" if a is _MISSING else a, "<absent>" if b is _MISSING else b) for k, a, b in out]


def differing_keys(recorded: Mapping, current: Mapping) -> list[str]:
    """The dotted keys whose values differ between two run descriptions (empty: the same run)."""
    return [key for key, _, _ in differences(recorded, current)]


def describe_differences(recorded: Mapping, current: Mapping, *, limit: int = 6) -> str:
    """One line naming each differing key with both values: ``seed: 1000 recorded, 1001 now; trials: ...``."""
    diffs = differences(recorded, current)
    parts = [f"{key}: {old!r} recorded, {new!r} now" for key, old, new in diffs[:limit]]
    if len(diffs) > limit:
        parts.append(f"and {len(diffs) - limit} more")
    return "; ".join(parts)
