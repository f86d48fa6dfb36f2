"""The environment every process the suite starts runs in: offline Hub, offscreen MuJoCo, one torch thread, no wandb.

One place for it (issue 17): the demo's steps, the benchmarks' subprocesses and the tests read :data:`RUN_ENV`; the
Makefile's ``RUN_ENV`` and ``examples/demo.sh`` spell the same block for the shell (a test checks they agree).
"""

from __future__ import annotations

import os

#: Defaults the caller's own environment overrides (``OMP_NUM_THREADS=2 make demo`` keeps its 2).
RUN_ENV: dict[str, str] = {
    "HF_HUB_OFFLINE": "1",
    "MUJOCO_GL": "egl",
    "OMP_NUM_THREADS": "1",
    "WANDB_MODE": "disabled",
    "TOKENIZERS_PARALLELISM": "false",
}


def child_env(**overrides: str) -> dict[str, str]:
    """This process's environment with :data:`RUN_ENV` filled in where unset, then ``overrides`` applied."""
    return {**RUN_ENV, **os.environ, **overrides}


def apply_run_env() -> None:
    """Fill :data:`RUN_ENV` into ``os.environ`` where unset (for code that starts no child but imports libraries)."""
    for key, value in RUN_ENV.items():
        os.environ.setdefault(key, value)
