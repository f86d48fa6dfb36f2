"""Pieces the bench scripts share: `lerobot train` / `lerobot eval` as subprocesses, and the one RESULTS.md writer.

Not a bench itself (``bench/run_all.py`` skips files starting with ``_``). Scripts import it with the bench folder
on ``sys.path`` (``python bench/x.py`` puts it there; each script also inserts its own folder, so loading one by
path works too).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

BIN = Path(sys.executable).parent
#: LeRobot's ``diffusion`` at a laptop size (U-Net 64/128/256), as rh_diffusion_success.py and learning.py run it.
DIFFUSION_SMALL = [
    "policy=diffusion", "policy.down_dims=[64,128,256]", "policy.n_obs_steps=2", "policy.horizon=16",
    "policy.n_action_steps=8", "policy.num_inference_steps=10", "policy.noise_scheduler_type=DDIM",
]  # fmt: skip
#: The first log line of the training loop, in lerobot-train and in the suite's fast data path.
TRAINING_STARTS = re.compile(r"Start offline training|cfg\.steps=\d+ dataset\.num_frames=")


def subprocess_env(threads: int) -> dict[str, str]:
    """The suite's run environment (``lerobot_embodied.runenv``) with ``OMP_NUM_THREADS=threads`` for the child."""
    from lerobot_embodied.runenv import child_env

    return child_env(OMP_NUM_THREADS=str(threads))


@dataclass
class TrainRun:
    """A finished ``lerobot train`` process.

    Attributes:
        launched: ``time.time()`` when the process was started.
        loop_started: ``time.time()`` when its training loop began (its first loop log line arrived; ``launched``
            when no such line was seen), so ``checkpoint_seconds`` leaves start-up (imports, dataset load) out.
        log: its stdout and stderr, interleaved.
    """

    launched: float
    loop_started: float
    log: str


def train(
    flags: list[str],
    root: Path,
    repo_id: str,
    out: Path,
    steps: int,
    *,
    threads: int,
    seed: int = 0,
    save_freq: int | None = None,
    log_freq: int = 100,
    batch_size: int = 64,
) -> TrainRun:
    """Run ``lerobot train`` on the dataset at ``root`` (CPU, ``num_workers=0``); raise with the log tail on failure.

    Args:
        flags: policy (and env) ``key=value`` flags, e.g. ``["policy=rh_diffusion", "env=fetch"]``.
        save_freq: checkpoint every this many steps (default: only at ``steps``).
    """
    cmd = [str(BIN / "lerobot"), "train", *flags, "policy.device=cpu", f"dataset.repo_id={repo_id}",
           f"dataset.root={root}", f"steps={steps}", f"batch_size={batch_size}", "num_workers=0", f"seed={seed}",
           f"save_freq={save_freq or steps}", f"log_freq={log_freq}", f"output_dir={out}"]  # fmt: skip
    launched = time.time()
    loop_started = None
    lines: list[str] = []
    with subprocess.Popen(
        cmd, env=subprocess_env(threads), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    ) as proc:
        for line in proc.stdout:  # stamped on arrival: LeRobot's own log times have 1 s resolution
            if loop_started is None and TRAINING_STARTS.search(line):
                loop_started = time.time()
            lines.append(line)
    log = "".join(lines)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}\n{log[-3000:]}")
    return TrainRun(launched, loop_started or launched, log)


def checkpoint_dir(out: Path, step: int) -> Path:
    """The ``pretrained_model`` folder that ``lerobot train output_dir=out`` wrote after ``step`` steps.

    Raises:
        FileNotFoundError: naming the steps that do have checkpoints (pass ``save_freq`` dividing ``step``).
    """
    found = {int(p.name): p for p in (out / "checkpoints").iterdir() if p.name.isdigit()}
    if step not in found:
        raise FileNotFoundError(
            f"no checkpoint after step {step} under {out / 'checkpoints'}; found steps {sorted(found)}. "
            "Train with a save_freq that divides every budget."
        )
    return found[step] / "pretrained_model"


def checkpoint_seconds(run: TrainRun, ckpt: Path) -> float:
    """Training seconds until ``ckpt``'s weights were written: its file mtime minus the loop start."""
    weights = ckpt / "model.safetensors"
    return (weights if weights.exists() else ckpt).stat().st_mtime - run.loop_started


def evaluate(
    ckpt: Path, env_flags: list[str], out: Path, n: int, *, threads: int, seed: int = 1000
) -> list[bool]:
    """``lerobot eval`` of ``ckpt`` on episodes seeded ``seed .. seed + n - 1``: success of each, in seed order."""
    cmd = [str(BIN / "lerobot"), "eval", f"policy.path={ckpt}", *env_flags, f"eval.n_episodes={n}",
           "eval.batch_size=10", f"seed={seed}", f"output_dir={out}"]  # fmt: skip
    proc = subprocess.run(cmd, env=subprocess_env(threads), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)}\n{proc.stderr[-3000:]}")
    info = json.loads((out / "eval_info.json").read_text())
    return [bool(s) for s in info["per_task"][0]["metrics"]["successes"]]


# --------------------------------------------------------------------------------------------------------------------
# RESULTS.md: generated blocks between markers. Every bench script writes through ``write_results_block``.

#: The results file every bench script writes its generated block into.
RESULTS = Path(__file__).resolve().with_name("RESULTS.md")


def begin_marker(name: str, command: str) -> str:
    """``<!-- BEGIN name: generated by `command`; edits are lost -->``."""
    return f"<!-- BEGIN {name}: generated by `{command}`; edits are lost -->"


def end_marker(name: str) -> str:
    """``<!-- END name -->``."""
    return f"<!-- END {name} -->"


def marked_block(name: str, command: str, body: str) -> str:
    """``body`` between ``name``'s BEGIN (naming ``command``) and END markers, ending in one newline."""
    return f"{begin_marker(name, command)}\n{body.strip(chr(10))}\n{end_marker(name)}\n"


#: A git merge-conflict line (``<<<<<<< ours``, ``=======``, ``>>>>>>> theirs``) at the start of a line.
CONFLICT_MARKER = re.compile(r"^(<{7}( .*)?|={7}|>{7}( .*)?)$", re.MULTILINE)


def write_marked_section(text: str, name: str, section: str, *, at_top: bool = False) -> str:
    """``text`` (RESULTS.md) with the block between ``name``'s markers replaced by ``section``.

    ``section`` carries its own markers (``marked_block``). Where ``text`` has none yet, it goes right under the
    ``# `` title (``at_top``) or at the end; everything outside the markers stays as it is.

    Raises:
        ValueError: ``text`` holds ``name``'s markers other than exactly one BEGIN followed by one END (a block
            cut by hand, or two copies), or a merge-conflict marker: nothing is guessed, it is to be fixed by hand.
    """
    conflict = CONFLICT_MARKER.search(text)
    if conflict:
        line = text.count("\n", 0, conflict.start()) + 1
        raise ValueError(
            f"the results file has a merge-conflict marker {conflict.group(0).strip()!r} at line {line}; "
            "resolve the conflict by hand, then rerun."
        )
    begin, end = f"<!-- BEGIN {name}:", end_marker(name)
    n_begin, n_end = text.count(begin), text.count(end)
    if (n_begin, n_end) == (1, 1) and text.index(begin) < text.index(end):
        start = text.index(begin)
        stop = text.index(end) + len(end)
        return text[:start] + section.rstrip("\n") + text[stop:]
    if (n_begin, n_end) != (0, 0):
        raise ValueError(
            f"the results file has {n_begin} '{begin}' and {n_end} '{end}' markers, or END before BEGIN; "
            f"expected one of each, BEGIN first. Fix the {name!r} block's markers by hand, then rerun."
        )
    if not at_top:
        return (text.rstrip("\n") + "\n\n" if text.strip() else "# Benchmark results\n\n") + section
    lines = text.splitlines(keepends=True)
    if lines and lines[0].startswith("# "):
        return lines[0] + "\n" + section + "\n" + "".join(lines[1:]).lstrip("\n")
    return "# Benchmark results\n\n" + section + "\n" + text


def write_results_block(
    name: str, command: str, body: str, *, at_top: bool = False, path: Path = RESULTS
) -> Path:
    """Replace (or add) the generated block ``name`` of ``path`` (``bench/RESULTS.md``) with ``body``; return ``path``.

    The one writer of RESULTS.md: ``body`` goes between ``marked_block``'s markers, text outside every block (dated
    findings) is kept. The file is written to a hidden sibling and renamed, so a crash leaves the old file whole.

    Raises:
        ValueError: the file's markers for ``name`` are malformed (see ``write_marked_section``).
    """
    old = path.read_text() if path.exists() else ""
    new = write_marked_section(old, name, marked_block(name, command, body), at_top=at_top)
    from lerobot_embodied.durable import atomic_write_text

    return atomic_write_text(path, new.rstrip("\n") + "\n")
