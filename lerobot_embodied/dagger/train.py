"""A DAgger round's training: the whole aggregate, LeRobot's own loop, through :mod:`lerobot_embodied.training`.

Round i trains from scratch (the default, as in Ross et al. 2011) or, with ``warm_start=true``, from round i-1's
weights; in this process (no new interpreter per round: no re-import of torch and the plugins), on the in-memory
data path where the dataset fits (``fast_data=auto``), or as ``num_processes`` DDP ranks (``launcher=accelerate``).
"""

from __future__ import annotations

import copy
import shutil
from pathlib import Path

from lerobot.configs.policies import PreTrainedConfig

from lerobot_embodied import training

from .aggregate import EXPERT_PLAN
from .config import DaggerRunConfig, DaggerRunError


def policy_for_training(cfg: DaggerRunConfig, prev_ckpt: Path | None) -> PreTrainedConfig:
    """The policy config round training starts from: round i-1's checkpoint (``warm_start``) or ``cfg.policy``."""
    if prev_ckpt is not None and cfg.warm_start:
        policy = PreTrainedConfig.from_pretrained(prev_ckpt)
        policy.pretrained_path = prev_ckpt
    else:
        policy = copy.deepcopy(cfg.policy)
        policy.pretrained_path = None
    policy.device = cfg.device
    policy.push_to_hub = False
    if cfg.lr is not None:
        target = getattr(policy, "learner", None) or policy
        if not hasattr(target, "optimizer_lr"):
            raise DaggerRunError(
                f"lr= is not supported for policy type {target.type!r} (it has no optimizer_lr)."
            )
        target.optimizer_lr = cfg.lr
    return policy


def _in_memory_options(cfg: DaggerRunConfig, tcfg) -> tuple[str, dict]:
    """``(fast_data, fast_train kwargs)`` for the round; refuses what needs the in-memory path and cannot have it."""
    if cfg.fast_data == "false":
        return "false", {}
    reasons = training.fast_path_reasons(tcfg)
    if not reasons:
        keep = cfg.warm_start and cfg.warm_start_stats == "fixed"
        plan = EXPERT_PLAN if cfg.labels == "expert_plan" else None
        return "true", {"reasons": [], "keep_pretrained_stats": keep, "action_plan": plan}
    if cfg.labels == "expert_plan":
        raise DaggerRunError(
            f"labels=expert_plan trains on the stored plans through the in-memory data path, which this run "
            f"cannot use ({'; '.join(reasons)}): remove that, or use labels=window."
        )
    if cfg.warm_start and cfg.warm_start_stats == "fixed":
        raise DaggerRunError(
            "warm_start_stats=fixed needs the in-memory data path, which this dataset cannot use (video, "
            "image augmentation, wandb or PEFT): use warm_start_stats=refit."
        )
    if cfg.fast_data == "true":
        raise DaggerRunError(
            "fast_data=true needs a dataset held in memory (no video, no image augmentation) and no wandb/PEFT; "
            "use fast_data=auto."
        )
    return "false", {}


def train_round(
    cfg: DaggerRunConfig, *, root: Path, train_dir: Path, prev_ckpt: Path | None, round_index: int
) -> Path:
    """Train on the whole dataset with LeRobot's own loop; returns the new ``pretrained_model`` folder."""
    from lerobot.configs.default import DatasetConfig, WandBConfig
    from lerobot.configs.train import TrainPipelineConfig

    if train_dir.exists():  # an interrupted training of this round: start it again
        shutil.rmtree(train_dir)
    train_dir.parent.mkdir(parents=True, exist_ok=True)
    tcfg = TrainPipelineConfig(
        dataset=DatasetConfig(repo_id=cfg.repo_id, root=str(root), video_backend="pyav"),
        policy=policy_for_training(cfg, prev_ckpt),
        output_dir=train_dir,
        job_name=f"dagger_round_{round_index}",
        seed=cfg.seed + round_index,
        num_workers=cfg.num_workers,
        batch_size=cfg.batch_size,
        steps=cfg.steps_per_round,
        env_eval_freq=0,
        log_freq=max(1, cfg.steps_per_round // 5),
        save_checkpoint=True,
        save_freq=cfg.steps_per_round,
        wandb=WandBConfig(enable=False),
    )
    last = train_dir / "checkpoints" / "last" / "pretrained_model"
    if cfg.launcher == "accelerate":
        _train_launched(cfg, tcfg, train_dir, round_index)
    else:
        fast_data, fast_kwargs = _in_memory_options(cfg, tcfg)
        training.train(tcfg, fast_data=fast_data, **fast_kwargs)
    if not last.exists():
        raise DaggerRunError(f"training of round {round_index} wrote no checkpoint at {last}.")
    return last


def _train_launched(cfg: DaggerRunConfig, tcfg, train_dir: Path, round_index: int) -> None:
    """A round's training as ``num_processes`` DDP ranks of lerobot-train (``launcher=accelerate``).

    The round's ``TrainPipelineConfig`` is written as JSON next to ``train_dir`` (draccus, the format of
    lerobot-train's own ``train_config.json``) and handed to ``lerobot.scripts.lerobot_train --config_path=...``
    under the launcher ``lerobot train launcher=accelerate`` uses (:func:`lerobot_embodied.training.launch_command`);
    LeRobot's Accelerator wraps the policy in DDP and rank 0 writes the checkpoint.
    """
    import sys

    import draccus

    config_path = train_dir.parent / f"round_{round_index}_train_config.json"
    with open(config_path, "w") as f, draccus.config_type("json"):  # as TrainPipelineConfig saves itself
        draccus.dump(tcfg, f, indent=2)
    cmd, proc = training.run_launched([f"--config_path={config_path}"], cfg.num_processes,
                                      stdout=sys.stdout, stderr=sys.stderr)  # fmt: skip
    last = train_dir / "checkpoints" / "last" / "pretrained_model"
    if proc.returncode != 0 or not last.exists():
        raise DaggerRunError(
            f"round {round_index}: {cfg.num_processes}-process training exited with status {proc.returncode} "
            f"and wrote {'no' if not last.exists() else 'a'} checkpoint at {last} (command: {' '.join(cmd)})."
        )
