"""The pause hook of the crash tests: stop a process at a named point so a test can kill it in a known state.

With ``<VAR>=<stage>[@<n>]`` in the environment, :func:`pause_point` prints ``paused:<stage>`` the n-th (default
first) time the process reaches ``stage`` and waits for a line on stdin; kill and concurrency tests act on that
state instead of sleeping. Variables: :data:`DAGGER_PAUSE_ENV` (the aggregate dataset's write sessions) and
:data:`HUB_PAUSE_ENV` (a push into the local Hub cache).
"""

from __future__ import annotations

import os
import sys
from collections import Counter

DAGGER_PAUSE_ENV = "LEROBOT_DAGGER_PAUSE"
HUB_PAUSE_ENV = "LEROBOT_EMBODIED_HUB_PAUSE"

_counts: Counter = Counter()


def pause_point(stage: str, var: str = DAGGER_PAUSE_ENV) -> None:
    """Pause at ``stage`` when the environment variable ``var`` asks for it (see the module docstring)."""
    spec = os.environ.get(var)
    if not spec:
        return
    name, _, nth = spec.partition("@")
    if name != stage:
        return
    _counts[var, stage] += 1
    if _counts[var, stage] == int(nth or 1):
        print(f"paused:{stage}", flush=True)
        sys.stdin.readline()
