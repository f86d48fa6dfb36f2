"""Running the demo's steps: each one the ``lerobot`` command a user would type, as a subprocess with its log.

:func:`run_step` runs one step; :func:`run_concurrently` runs independent steps at the same time (BC's training and
DAgger: each a one-thread process, so the two use both cores), their output prefixed with the step's name. Every
step records its wall time, the CPU seconds of its process (``os.wait4``) and when it started, so the report shows
how busy the cores were.
"""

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
    #: When it started, seconds after the demo's start.
    started: float = 0.0
    #: User + system CPU seconds of its process (with the children it waited for).
    cpu_seconds: float = 0.0
    #: The 1-min load average while it ran: {"mean", "max"} (set by the demo from its LoadSampler).
    load: dict[str, float] = field(default_factory=dict)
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
        self.times = [time.perf_counter()]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(every,), daemon=True)
        self._thread.start()

    def _run(self, every: float) -> None:
        while not self._stop.wait(every):
            self.samples.append(os.getloadavg()[0])
            self.times.append(time.perf_counter())

    def stop(self) -> dict[str, float]:
        """Stop sampling; returns ``{"mean", "max", "end"}`` of the 1-min load average."""
        self._stop.set()
        self._thread.join()
        self.samples.append(os.getloadavg()[0])
        self.times.append(time.perf_counter())
        return {
            "mean": sum(self.samples) / len(self.samples),
            "max": max(self.samples),
            "end": self.samples[-1],
        }

    def window(self, start: float, end: float) -> dict[str, float]:
        """``{"mean", "max"}`` of the samples taken between ``start`` and ``end`` (``time.perf_counter``), or of the
        sample nearest to them when none fell inside."""
        inside = [v for t, v in zip(self.times, self.samples) if start <= t <= end]
        if not inside:
            nearest = min(range(len(self.times)), key=lambda i: abs(self.times[i] - end))
            inside = [self.samples[nearest]]
        return {"mean": sum(inside) / len(inside), "max": max(inside)}


def _reap(proc: subprocess.Popen) -> tuple[int, float]:
    """Wait for ``proc``; ``(exit status, user + system CPU seconds)`` from ``os.wait4``."""
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, usage.ru_utime + usage.ru_stime


def _start(step: Step, t0: float) -> subprocess.Popen:
    step.started = time.perf_counter() - t0
    return subprocess.Popen(
        [*_lerobot_executable(), *step.argv], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=step_env()
    )


def run_step(
    step: Step, *, index: int, total: int, t0: float, watch: tuple[Path, int, str] | None = None
) -> Step:
    """Run ``lerobot *step.argv`` in a fresh process, echoing its output (and progress bars) and logging it."""
    elapsed = time.perf_counter() - t0
    print(f"\n== [{index}/{total}] {step.name}  (t+{elapsed:.0f}s)\n$ {step.command}", flush=True)
    start = time.perf_counter()
    stop = threading.Event()
    watcher = None
    if watch is not None:
        watcher = threading.Thread(target=_watch_lines, args=(*watch, stop), daemon=True)
        watcher.start()
    Path(step.log).parent.mkdir(parents=True, exist_ok=True)
    with open(step.log, "wb") as log:
        proc = _start(step, t0)
        assert proc.stdout is not None
        while chunk := proc.stdout.read1(4096):
            log.write(chunk)
            if watch is None:  # a watched step's own output would tear the bar: it goes to the log only
                sys.stdout.buffer.write(chunk)
                sys.stdout.buffer.flush()
        step.returncode, step.cpu_seconds = _reap(proc)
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


def _echo_lines(step: Step, proc: subprocess.Popen, every: float = 15.0) -> None:
    """Log ``proc``'s output to ``step.log`` and echo it line by line prefixed with the step's name; progress-bar
    redraws (text ended by a carriage return) are echoed at most every ``every`` seconds (two bars would tear)."""
    import codecs
    import re

    assert proc.stdout is not None
    decode = codecs.getincrementaldecoder("utf-8")(errors="replace").decode
    prefix, pending, last_bar = f"[{step.name}] ", "", 0.0
    with open(step.log, "wb") as log:
        while chunk := proc.stdout.read1(4096):
            log.write(chunk)
            parts = re.split(r"(\r\n|\r|\n)", pending + decode(chunk))
            pending = parts[-1]  # text, separator, text, separator, ..., the unfinished tail
            for text, sep in zip(parts[0:-1:2], parts[1::2], strict=True):
                if not (text := text.strip()):
                    continue
                if sep == "\r":  # a progress bar's redraw
                    if time.monotonic() - last_bar < every:
                        continue
                    last_bar = time.monotonic()
                print(prefix + text, flush=True)
    if pending.strip():
        print(prefix + pending.strip(), flush=True)


def run_concurrently(steps: list[Step], *, first_index: int, total: int, t0: float) -> list[Step]:
    """Run independent steps at the same time, each ``lerobot *argv`` in its own process (one torch thread each:
    on 2 cores the two use both), their output logged and echoed with the step's name in front.

    Raises:
        StepFailedError: after all have ended, naming the first step that exited non-zero and its log.
    """
    elapsed = time.perf_counter() - t0
    for i, step in enumerate(steps):
        print(
            f"\n== [{first_index + i}/{total}] {step.name}  (t+{elapsed:.0f}s, concurrently)\n$ {step.command}"
        )
    running = []
    for step in steps:
        Path(step.log).parent.mkdir(parents=True, exist_ok=True)
        proc = _start(step, t0)
        reader = threading.Thread(target=_echo_lines, args=(step, proc), daemon=True)
        reader.start()
        running.append((step, proc, reader))
    for step, proc, reader in running:
        step.returncode, step.cpu_seconds = _reap(proc)
        reader.join()
        step.seconds = time.perf_counter() - t0 - step.started
        print(
            f"-- {step.name}: exit {step.returncode} in {step.seconds:.1f}s, {step.cpu_seconds:.0f} CPU-s "
            f"(log {step.log})",
            flush=True,
        )
    for step in steps:
        if step.returncode != 0:
            raise StepFailedError(f"step {step.name!r} failed with exit {step.returncode}; see {step.log}.")
    return steps
