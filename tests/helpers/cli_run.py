"""Run a suite command in a subprocess the way the e2e tests do: offline, one torch thread, output kept on failure."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

#: The folder of this interpreter's scripts (``lerobot``, ``lerobot-eval``, ...).
BIN = Path(sys.executable).parent


def run_ok(cmd: list[str], cwd: Path, timeout: int = 600) -> subprocess.CompletedProcess:
    """Run ``cmd`` in ``cwd`` (one torch thread, offline Hub, no wandb); assert exit 0, showing the output tails."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, (
        f"{' '.join(cmd)}\nSTDOUT\n{proc.stdout[-3000:]}\nSTDERR\n{proc.stderr[-3000:]}"
    )
    return proc
