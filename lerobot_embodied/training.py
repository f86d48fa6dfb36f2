"""The one way the suite trains: LeRobot's own loop, on the in-memory data path where it fits, or under a launcher.

``lerobot train`` (:mod:`lerobot_embodied.commands.train`) and every DAgger round
(:mod:`lerobot_embodied.dagger.train`) call these:

* :func:`fast_path_reasons`: why a ``TrainPipelineConfig`` cannot train on the in-memory data path
  (:mod:`lerobot_embodied.fast_data`: LeRobot's own step, sampler and checkpoints, batches gathered from tensors);
  empty when it can.
* :func:`train`: one training in this process, ``fast_data=auto|true|false``, as ``lerobot-train`` would run it
  (LeRobot's ``validate()`` reads ``sys.argv``: :func:`lerobot_train_argv` shows it a bare command line).
* :func:`launch_command` / :func:`run_launched`: ``num_processes`` DDP ranks of ``lerobot-train``
  (``launcher=accelerate``).
"""

from __future__ import annotations

import functools
import logging
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager

log = logging.getLogger("lerobot_embodied.training")

FAST_DATA_CHOICES = ("auto", "true", "false")
LAUNCHERS = ("none", "accelerate")


def option_problem(*, fast_data: str, launcher: str, num_processes: int) -> str | None:
    """What cannot work in ``fast_data=`` / ``launcher=`` / ``num_processes=`` (the keys ``lerobot train`` and
    ``lerobot dagger`` share), as a one-line message naming the value and the fix; None when they can."""
    if fast_data not in FAST_DATA_CHOICES:
        return f"fast_data must be auto, true or false, got {fast_data!r}."
    if launcher not in LAUNCHERS:
        return f"launcher must be none or accelerate, got {launcher!r}. E.g. launcher=accelerate."
    if num_processes < 1:
        return f"num_processes must be a positive integer, got {num_processes}. E.g. num_processes=2."
    if num_processes > 1 and launcher == "none":
        return f"num_processes={num_processes} needs launcher=accelerate (one process trains without a launcher)."
    return None


@contextmanager
def lerobot_train_argv(argv: list[str] | None = None) -> Iterator[None]:
    """``sys.argv`` set to ``argv`` (default: a bare ``lerobot-train``) while LeRobot's training code runs."""
    saved = sys.argv
    sys.argv = list(argv) if argv is not None else ["lerobot-train"]
    try:
        yield
    finally:
        sys.argv = saved


def fast_path_reasons(tcfg) -> list[str]:
    """Why ``tcfg`` (a ``TrainPipelineConfig``) cannot use the in-memory data path; empty when it can.

    The config's own needs (:func:`~lerobot_embodied.fast_data.fast_path_blockers`: video, image augmentation,
    env evaluation, wandb, PEFT, ...), then the dataset's (:func:`~lerobot_embodied.fast_data.in_memory_blockers`:
    features it cannot hold, more frames or image bytes than fit).
    """
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    from lerobot_embodied.fast_data import fast_path_blockers, in_memory_blockers

    reasons = fast_path_blockers(tcfg)
    if not reasons:
        meta = LeRobotDatasetMetadata(
            tcfg.dataset.repo_id, root=tcfg.dataset.root, revision=getattr(tcfg.dataset, "revision", None)
        )
        reasons += in_memory_blockers(meta.features, meta.total_frames)
    return reasons


def dataset_fits_in_memory(repo_id: str | None, root: str | None) -> bool:
    """True when the local dataset ``repo_id`` at ``root`` can train on the in-memory path (its features fit)."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    from lerobot_embodied.fast_data import in_memory_blockers

    if repo_id is None:
        return False
    try:
        meta = LeRobotDatasetMetadata(repo_id, root=root)
    except Exception:  # not local (yet): let lerobot-train resolve it
        return False
    return not in_memory_blockers(meta.features, meta.total_frames)


def train(
    tcfg,
    *,
    fast_data: str = "auto",
    argv: list[str] | None = None,
    reasons: list[str] | None = None,
    **fast_kwargs,
) -> str:
    """Train ``tcfg`` in this process with LeRobot's loop; returns the path taken, ``"fast"`` or ``"lerobot"``.

    Args:
        tcfg: the ``TrainPipelineConfig``.
        fast_data: ``auto`` (the in-memory path when :func:`fast_path_reasons` is empty, else lerobot-train with a
            log line saying why), ``true`` (the same: the fallback is logged) or ``false`` (lerobot-train).
        argv: the command line LeRobot's ``validate()`` sees (it re-reads ``--policy.path``); default a bare
            ``lerobot-train`` (a config built in code).
        reasons: :func:`fast_path_reasons` when the caller computed them already.
        fast_kwargs: for :func:`~lerobot_embodied.fast_data.fast_train` (``keep_pretrained_stats``, ``action_plan``).
    """
    from lerobot.scripts.lerobot_train import train as lerobot_train

    if fast_data not in FAST_DATA_CHOICES:
        raise ValueError(f"fast_data must be one of {FAST_DATA_CHOICES}, got {fast_data!r}.")
    trainer, path = lerobot_train, "lerobot"
    if fast_data != "false":
        from lerobot_embodied.fast_data import fast_train

        reasons = fast_path_reasons(tcfg) if reasons is None else reasons
        if reasons:
            logging.warning(f"fast data path not used ({', '.join(reasons)}): running lerobot-train as is")
        else:
            trainer, path = functools.partial(fast_train, **fast_kwargs), "fast"
    root_logger = logging.getLogger()
    level = root_logger.level
    with lerobot_train_argv(argv):
        try:
            trainer(tcfg)
        finally:
            root_logger.setLevel(level)  # LeRobot's init_logging resets it
    return path


def launch_command(flags: list[str], num_processes: int, *, gpus: int) -> list[str]:
    """The multi-process ``lerobot-train`` command ``launcher=accelerate`` runs.

    With at least ``num_processes`` CUDA devices: ``accelerate launch --multi_gpu --num_processes N -m
    lerobot.scripts.lerobot_train FLAGS``. On CPU, accelerate's multi-CPU mode needs MPI, so the same script runs
    under PyTorch's own launcher (``python -m torch.distributed.run --nproc_per_node N``), whose environment
    LeRobot's ``Accelerator`` picks up (DDP over gloo). The fast data path is single-process: multi-process runs
    go through lerobot-train's own data path, whose sampler gives each rank its shard.
    """
    script = ["-m", "lerobot.scripts.lerobot_train", *flags]
    if gpus >= num_processes:
        return [sys.executable, "-m", "accelerate.commands.launch", "--multi_gpu",
                "--num_processes", str(num_processes), *script]  # fmt: skip
    return [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", str(num_processes),
            *script]  # fmt: skip


def run_launched(flags: list[str], num_processes: int, *, threads: int | None = None, **run_kwargs):
    """Run :func:`launch_command` (``OMP_NUM_THREADS``: ``threads``, else the environment's, else 1 per rank);
    returns ``(command, CompletedProcess)``."""
    import torch

    cmd = launch_command(flags, num_processes, gpus=torch.cuda.device_count())
    env = {**os.environ, "OMP_NUM_THREADS": str(threads or os.environ.get("OMP_NUM_THREADS", "1"))}
    return cmd, subprocess.run(cmd, env=env, **run_kwargs)
