"""Close live envs before interpreter shutdown.

MuJoCo's EGL contexts are freed in ``__del__``; at interpreter exit the EGL module is torn down first and every
unclosed renderer prints a ``TypeError`` traceback. Envs register here right after creating a renderer and are
closed by an ``atexit`` hook. MuJoCo registers ``eglTerminate`` with ``atexit`` when it first opens the display,
and ``atexit`` runs hooks last-in first-out, so the hook is re-registered on every ``track`` to run before it.
"""

from __future__ import annotations

import atexit
import contextlib
import weakref
from typing import Any

_LIVE: weakref.WeakSet[Any] = weakref.WeakSet()


def track(env: Any) -> None:
    """Close ``env`` (anything with ``close()``) at interpreter exit if it is still alive."""
    _LIVE.add(env)
    atexit.unregister(_close_all)
    atexit.register(_close_all)


def _close_all() -> None:
    for env in list(_LIVE):
        with contextlib.suppress(Exception):  # best effort at shutdown
            env.close()
