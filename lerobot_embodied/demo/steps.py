"""Running the demo's steps: each one the ``lerobot`` command a user would type, as a subprocess with its log."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class Step:
    """One command of the demo: what ran, for how long, with which exit status, and where its log is."""

    name: str
    argv: list[str]
    log: str
    seconds: float = 0.0
    returncode: int | None = None
    outputs: dict[str, str] = field(default_factory=dict)

    @property
    def command(self) -> str:
        """The command line as a user types it (``lerobot ...``)."""
        return shlex.join(["lerobot", *self.argv])


class StepFailedError(RuntimeError):
    """A step's command exited non-zero; the message names the step and its log."""


def _lerobot_executable() -> list[str]:
    """The ``lerobot`` command of this interpreter's environment (falls back to ``python -m``)."""
    exe = Path(sys.executable).with_name("lerobot")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("lerobot")
    return [found] if found else [sys.executable, "-m", "lerobot_embodied.cli"]


def step_env() -> dict[str, str]:
    """The environment of every step: :data:`lerobot_embodied.runenv.RUN_ENV` unless the caller set otherwise."""
    from lerobot_embodied.runenv import child_env

    return child_env(PYTHONUNBUFFERED="1")


def _watch_lines(path: Path, total: int, desc: str, stop: threading.Event) -> None:
    """A progress bar over the lines of a growing JSONL file (for steps that print none of their own)."""
    from tqdm import tqdm

    def count() -> int:
        if not path.exists():
            return 0
        with path.open() as f:
            return sum(1 for _ in f)

    with tqdm(total=total, desc=desc, unit="ep", mininterval=1.0) as bar:
        while not stop.wait(1.0):
            bar.update(max(0, count() - bar.n))
        bar.update(max(0, count() - bar.n))


class LoadSampler:
    """Samples the 1-min load average every ``every`` seconds in a thread (the demo shares the CPU with others)."""

    def __init__(self, every: float = 5.0):
        self.samples = [os.getloadavg()[0]]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(every,), daemon=True)
        self._thread.start()

    def _run(self, every: float) -> None:
        while not self._stop.wait(every):
            self.samples.append(os.getloadavg()[0])

    def stop(self) -> dict[str, float]:
        """Stop sampling; returns ``{"mean", "max", "end"}`` of the 1-min load average."""
        self._stop.set()
        self._thread.join()
        self.samples.append(os.getloadavg()[0])
        return {
            "mean": sum(self.samples) / len(self.samples),
            "max": max(self.samples),
            "end": self.samples[-1],
        }


def run_step(
    step: Step, *, index: int, total: int, t0: float, watch: tuple[Path, int, str] | None = None
) -> Step:
    """Run ``lerobot *step.argv`` in a fresh process, echoing its output (and progress bars) and logging it."""
    elapsed = time.perf_counter() - t0
    print(f"\n== [{index}/{total}] {step.name}  (t+{elapsed:.0f}s)\n$ {step.command}", flush=True)
    Path(step.log).parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    stop = threading.Event()
    watcher = None
    if watch is not None:
        watcher = threading.Thread(target=_watch_lines, args=(*watch, stop), daemon=True)
        watcher.start()
    with open(step.log, "wb") as log:
        proc = subprocess.Popen(
            [*_lerobot_executable(), *step.argv],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=step_env(),
        )
        assert proc.stdout is not None
        while chunk := proc.stdout.read1(4096):
            log.write(chunk)
            if watch is None:  # a watched step's own output would tear the bar: it goes to the log only
                sys.stdout.buffer.write(chunk)
                sys.stdout.buffer.flush()
        step.returncode = proc.wait()
    stop.set()
    if watcher is not None:
        watcher.join()
        tail = Path(step.log).read_text(errors="replace").splitlines()[-8:]
        print(
            "\n".join(line for line in tail if "\r" not in line and "%|" not in line and line.strip()),
            flush=True,
        )
    step.seconds = time.perf_counter() - start
    print(f"-- {step.name}: exit {step.returncode} in {step.seconds:.1f}s (log {step.log})", flush=True)
    if step.returncode != 0:
        raise StepFailedError(f"step {step.name!r} failed with exit {step.returncode}; see {step.log}.")
    return step
