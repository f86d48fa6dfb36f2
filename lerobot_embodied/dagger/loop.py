"""The DAgger round loop around any LeRobot policy, with a stateless simulated expert.

    from lerobot_embodied.dagger.loop import DaggerRunConfig, run_dagger
    records = run_dagger(DaggerRunConfig(env=FetchEnv(task="FetchPush-v4"), policy=DaggerConfig(learner=...), ...))

Round 0: ``demo_episodes`` expert demonstrations (beta = 1), then behaviour cloning. Round i >= 1: roll out the
mixture (expert action with probability beta_i, else the round i-1 learner's) and label EVERY visited state with
the expert; append to the same LeRobotDataset with provenance; retrain through LeRobot's own training loop
(``lerobot.scripts.lerobot_train.train``, warm-started from round i-1 or from scratch); evaluate the learner
alone on fixed seeds. With ``labels=expert_plan`` each labelled state also stores the expert's own H-step plan
from a restored copy of the simulator (``env.expert_plan(H)``), the learner trains on it instead of LeRobot's action
window (the in-memory data path), and the state costs H expert queries in the budget. Outputs under ``out``:

    out/dataset/                          the aggregated LeRobotDataset (unless root= is given)
    out/checkpoints/round_<i>/pretrained_model/   one checkpoint per round (loadable like any policy)
    out/train/round_<i>/                  lerobot-train's output dir of that round
    out/rounds.json                       one record per completed round (see ``RoundRecord``)
    out/learning_curve.png                success (Wilson interval) against expert labels spent

``resume=true`` continues a killed run: finished rounds are skipped, a round whose episodes are partly in the
dataset collects only the missing ones (same seeds), an unfinished training restarts. A resume must describe the
same run: ``rounds.json`` records the run-defining arguments when the run starts (``config``, never rewritten) and
a resume whose arguments differ (beta, episodes_per_round, seed, env.task, the learner, ...; see
:func:`run_identity`) is refused, naming the keys. ``rounds`` may grow: a resume can add rounds.
"""

from __future__ import annotations

import functools
import json
import logging
import os
import shutil
import sys
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path

import numpy as np
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
from lerobot.teleoperators.config import TeleoperatorConfig

from lerobot_embodied.durable import atomic_write_json, swap_in

from .aggregate import EXPERT_LABELER
from .rollout import Gate, StudentView, load_learner, run_batch
from .schedules import parse_schedule
from .teleop import DEFAULT_KEYS, HUMAN_LABELER, TeleopExpert

log = logging.getLogger("lerobot_embodied.dagger")


class DaggerRunError(RuntimeError):
    """A DAgger run that cannot start or continue as configured; the message says what to change."""


@dataclass(kw_only=True)
class DaggerRunConfig:
    """Options of ``lerobot dagger`` / :func:`run_dagger`."""

    # The task: env=fetch env.task=FetchPush-v4 (any registered env whose envs have expert_action()).
    env: EnvConfig | None = None
    # The policy to train: policy.learner.type=<type> (wrapped as --policy.type=dagger), or policy=<type> directly.
    policy: PreTrainedConfig | None = None
    # Mixture rounds after round 0 (round 0 = expert demonstrations + behaviour cloning).
    rounds: int = 3
    # Episodes rolled out per mixture round.
    episodes_per_round: int = 10
    # Expert demonstrations of round 0 (default: episodes_per_round).
    demo_episodes: int | None = None
    # Beta schedule: constant:C, linear, linear:R, exp:D or a list 0.9,0.5,0.2 (one value per mixture round).
    beta: str = "exp:0.7"
    # `dagger` (beta coins, every visited state labelled) or `hg_dagger` (expert takes over beyond hg_threshold;
    # only takeover frames are labelled and aggregated).
    variant: str = "dagger"
    # variant=dagger: who acts is decided `per_step` (one beta coin per env step, Ross et al.) or `per_chunk` (one
    # coin per executed chunk of the learner's n_action_steps: a chunk runs whole or the expert acts for its length,
    # so a chunked learner's plan is never interleaved with expert steps). Equal for per-step learners (Ta = 1).
    mixing: str = "per_step"
    # What a chunked learner's chunk is trained toward. `window` (LeRobot's action window: the expert's labels at
    # the states the rollout visited next, t..t+H-1) or `expert_plan` (the expert's own H-step rollout from s_t on a
    # copy of the simulator, restored exactly: what the expert would do from there). expert_plan stores an
    # `expert_plan` (H, A) column, trains through the in-memory data path (fast_data=auto/true), needs a chunked
    # learner (H = its action window, > 1) and an env with expert_plan(); each labelled state then costs H expert
    # queries, and rounds.json's expert_labels_spent counts queries (H per labelled state), so compare the two
    # per expert query.
    labels: str = "window"
    # HG-DAgger: the expert takes over while ||a_expert - a_learner||_2 exceeds this (action units).
    hg_threshold: float = 0.5
    # Risk-gated (variant=risk_gated): the learner asks for the expert where the std across risk_samples sampled
    # chunks (normalized action units, mean over the chunk) exceeds risk_threshold; the expert then acts and labels
    # for risk_hold steps (default: the learner's n_action_steps), at most query_budget labels per round (None:
    # unlimited). Needs a stochastic learner whose predict_action_chunk takes histories (rh_diffusion).
    risk_threshold: float = 0.2
    risk_samples: int = 8
    risk_hold: int | None = None
    query_budget: int | None = None
    # Human-gated (variant=human_gated): a person is the expert through a LeRobot teleoperator, e.g.
    # teleop.type=keyboard_ee or teleop.type=gamepad (needs n_envs=1): round 0 is their demonstrations, later rounds
    # let the learner drive and record only the frames where they take over (the teleoperator's intervention event).
    teleop: TeleoperatorConfig | None = None
    # The teleoperator's action keys in the env's action order, and the scale/offset mapping them to env actions
    # (defaults fit keyboard_ee/gamepad on Fetch: deltas in 5 cm units, gripper {0,1,2} -> {-1,0,1}).
    teleop_keys: list[str] = field(default_factory=lambda: list(DEFAULT_KEYS))
    teleop_scale: list[float] | None = None
    teleop_offset: list[float] | None = None
    # Human-gated: pace the steps at the env's fps (false: as fast as the person's device answers).
    realtime: bool = True
    # Teacher-student: what the learner sees. `full` (every observation the env gives) or `proprio` (no
    # environment_state: only the robot's own state and the camera, so needs env.obs_type=pixels_agent_pos). The
    # expert always labels from the simulator's true state. Combine with env.randomize.* for sim-to-real training.
    student: str = "full"
    # Teacher-student: std of Gaussian noise on the student's agent_pos (state units; seeded per episode), 0 = none.
    state_noise: float = 0.0
    # Training steps per round (lerobot-train --steps).
    steps_per_round: int = 1000
    # Training batch size.
    batch_size: int = 64
    # Learning rate override (None = the learner's preset).
    lr: float | None = None
    # Warm-start round i from round i-1's weights (false, the default: retrain from scratch on the whole aggregate
    # each round, as in Ross et al. 2011). Until 2026-12-20 warm-started rounds ran without normalization (the
    # wrapper's empty normalization_mapping reached LeRobot's fine-tuning override); the FetchReach measurement that
    # made from-scratch the default (warm rounds 0.56 -> 0.24 -> 0.38, bench/RESULTS.md, dagger) predates that fix.
    warm_start: bool = False
    # Warm start: the normalization of the fine-tuned rounds. `refit` (LeRobot's fine-tuning: the new aggregate's
    # statistics installed under weights trained on the old ones) or `fixed` (round 0's statistics kept for every
    # round, as lerobot-train keeps a checkpoint's on resume; needs the in-memory data path, fast_data=auto/true).
    warm_start_stats: str = "refit"
    # Evaluation episodes per round (learner alone, seeds eval_seed + j, the same every round).
    eval_episodes: int = 20
    # First evaluation seed (default 1_000_000 + seed, disjoint from the training seeds).
    eval_seed: int | None = None
    # Confidence level of the Wilson intervals.
    level: float = 0.95
    # Envs stepped in lockstep (the learner sees them as one batch).
    n_envs: int = 5
    # Dataset repo id and folder (default out/dataset).
    repo_id: str = "local/dagger"
    root: str | None = None
    # Output folder (checkpoints, rounds.json, learning_curve.png).
    out: str = "outputs/dagger"
    # Seed: episode j of round i is reset with seed + 100_000 * i + j; training uses seed + i.
    seed: int = 0
    # Continue a run in `out` from its last completed round.
    resume: bool = False
    # Torch device for training and rollouts.
    device: str = "cpu"
    # Dataloader workers of lerobot-train.
    num_workers: int = 0
    # Train through the suite's in-memory data path (lerobot_embodied.fast_data: LeRobot's own step, sampler and
    # checkpoints, batches gathered from tensors) when the dataset fits in memory: auto, true or false.
    fast_data: str = "auto"
    # How each round's training runs: `none` (in this process) or `accelerate` (num_processes DDP ranks of
    # lerobot-train, the command `lerobot train launcher=accelerate` builds: accelerate on GPUs, PyTorch's launcher
    # over gloo on a CPU). Multi-process rounds use lerobot-train's own data path, whose sampler shards per rank.
    launcher: str = "none"
    # DDP ranks of each round's training with launcher=accelerate.
    num_processes: int = 1
    # Store camera frames as MP4 (pixels observations only).
    video: bool = False
    # Extra lerobot-train flags appended verbatim, e.g. ["--log_freq=50"].
    train_args: list[str] = field(default_factory=list)


@dataclass(kw_only=True)
class RoundRecord:
    """One line of ``rounds.json``."""

    round: int
    beta: float
    variant: str
    episodes: int  # episodes collected this round
    frames: int  # frames aggregated (stored) this round
    expert_labels: int  # expert labels stored this round (every stored frame carries one: == frames)
    expert_labels_total: int  # expert labels in the dataset after this round (what the learner trains on)
    # Expert queries this round, stored or not: a discarded one-frame takeover still cost a label (episodes
    # collected before a resume count their stored frames: their queries were not recorded). One query per label
    # with labels=window; H per label with labels=expert_plan (the label and H - 1 more plan steps).
    expert_labels_spent: int
    expert_labels_spent_total: int  # expert queries up to and including this round (the budget spent)
    expert_executed: int  # frames this round where the expert's action was executed
    takeovers: int  # HG-DAgger takeovers / risk-gated expert requests this round (0 for dagger)
    rollout_success_rate: float | None  # success of the collection rollouts (mixture) this round; None when a
    # resume found every episode of the round already collected (their outcomes were not recorded)
    success_rate: float  # evaluation success of the learner trained after this round
    ci_low: float
    ci_high: float
    ci_method: str
    eval_episodes: int
    eval_successes: list[bool]
    checkpoint: str
    seconds: dict[
        str, float
    ]  # collect, train, eval wall-clock; expert_query, learner_inference within collect
    # The do-nothing floor of the evaluation seeds (the suite's env types; None otherwise): how many of them a policy
    # that never moves solves, and the learner's successes on the others.
    floor: int | None = None
    beyond_floor: int | None = None
    # Expert queries per labelled state: 1 (labels=window) or H (labels=expert_plan, the plan's length).
    queries_per_label: int = 1


def episode_seed(cfg: DaggerRunConfig, round_index: int, j: int) -> int:
    """Reset seed of episode ``j`` of round ``round_index``."""
    return int(cfg.seed + 100_000 * round_index + j)


VARIANTS = ("dagger", "hg_dagger", "risk_gated", "human_gated")
MIXINGS = ("per_step", "per_chunk")
LABELS = ("window", "expert_plan")


def plan_horizon(cfg: DaggerRunConfig) -> int:
    """H of ``labels=expert_plan``: the steps of the learner's action window at or after the frame
    (``max(action_delta_indices) + 1``); 0 for ``labels=window``.

    Raises:
        DaggerRunError: ``labels=expert_plan`` with a learner that predicts one action (no window, or H = 1):
            its plan would be its label, exactly ``labels=window``.
    """
    if cfg.labels != "expert_plan":
        return 0
    learner = getattr(cfg.policy, "learner", None) or cfg.policy
    deltas = learner.action_delta_indices
    horizon = max(deltas) + 1 if deltas else 1
    if horizon < 2:
        raise DaggerRunError(
            f"labels=expert_plan trains a chunk toward the expert's plan, but learner {learner.type!r} predicts one "
            f"action per state (action_delta_indices={deltas}), where a plan is its label: use labels=window, or "
            "a chunked learner (e.g. policy.learner.horizon=16)."
        )
    return int(horizon)


def _validate(cfg: DaggerRunConfig) -> None:
    if cfg.env is None:
        raise DaggerRunError("dagger needs an env, e.g. env=fetch env.task=FetchPush-v4.")
    if cfg.policy is None:
        raise DaggerRunError(
            "dagger needs a learner, e.g. policy.learner.type=rh_diffusion (or policy=<type> to train it bare)."
        )
    for name in ("rounds",):
        if getattr(cfg, name) < 0:
            raise DaggerRunError(f"{name} must be >= 0, got {getattr(cfg, name)}.")
    for name in ("episodes_per_round", "steps_per_round", "batch_size", "eval_episodes", "n_envs"):
        if getattr(cfg, name) < 1:
            raise DaggerRunError(f"{name} must be >= 1, got {getattr(cfg, name)}.")
    if cfg.demo_episodes is not None and cfg.demo_episodes < 1:
        raise DaggerRunError(f"demo_episodes must be >= 1, got {cfg.demo_episodes}.")
    if cfg.fast_data not in ("auto", "true", "false"):
        raise DaggerRunError(f"fast_data must be auto, true or false, got {cfg.fast_data!r}.")
    if cfg.warm_start_stats not in ("refit", "fixed"):
        raise DaggerRunError(f"warm_start_stats must be refit or fixed, got {cfg.warm_start_stats!r}.")
    if cfg.warm_start_stats == "fixed" and cfg.fast_data == "false":
        raise DaggerRunError(
            "warm_start_stats=fixed keeps round 0's statistics through the suite's data path; lerobot-train "
            "(fast_data=false) installs the dataset's: use fast_data=auto, or warm_start_stats=refit."
        )
    if cfg.launcher not in ("none", "accelerate"):
        raise DaggerRunError(
            f"launcher must be none or accelerate, got {cfg.launcher!r}. E.g. launcher=accelerate."
        )
    if cfg.num_processes < 1:
        raise DaggerRunError(f"num_processes must be >= 1, got {cfg.num_processes}. E.g. num_processes=2.")
    if cfg.num_processes > 1 and cfg.launcher == "none":
        raise DaggerRunError(
            f"num_processes={cfg.num_processes} needs launcher=accelerate (one process trains without a launcher)."
        )
    if cfg.launcher == "accelerate":
        for bad, why in (
            (cfg.fast_data == "true", "fast_data=true (the in-memory path trains in one process): drop it"),
            (cfg.labels == "expert_plan", "labels=expert_plan (it trains through the in-memory path): use labels=window"),
            (cfg.warm_start and cfg.warm_start_stats == "fixed",
             "warm_start_stats=fixed (kept through the in-memory path): use warm_start_stats=refit"),
        ):  # fmt: skip
            if bad:
                raise DaggerRunError(
                    f"launcher=accelerate runs lerobot-train's own data path; it cannot do {why}."
                )
    if cfg.mixing not in MIXINGS:
        raise DaggerRunError(f"mixing must be one of {', '.join(MIXINGS)}, got {cfg.mixing!r}.")
    if cfg.mixing == "per_chunk" and cfg.variant != "dagger":
        raise DaggerRunError(
            f"mixing=per_chunk decides DAgger's beta coins; variant={cfg.variant} gates the expert its own way: "
            "use variant=dagger, or leave mixing at per_step."
        )
    if cfg.variant not in VARIANTS:
        raise DaggerRunError(f"variant must be one of {', '.join(VARIANTS)}, got {cfg.variant!r}.")
    if cfg.labels not in LABELS:
        raise DaggerRunError(f"labels must be one of {', '.join(LABELS)}, got {cfg.labels!r}.")
    if cfg.labels == "expert_plan":
        if cfg.variant == "human_gated":
            raise DaggerRunError(
                "labels=expert_plan rolls the expert out on a copy of the simulator; a person at a teleoperator "
                "cannot plan that way: use labels=window with variant=human_gated."
            )
        if cfg.fast_data == "false":
            raise DaggerRunError(
                "labels=expert_plan trains on the stored plans through the suite's in-memory data path; "
                "lerobot-train (fast_data=false) reads LeRobot's action window: use fast_data=auto, or labels=window."
            )
        if cfg.video:
            raise DaggerRunError(
                "labels=expert_plan needs the in-memory data path, which does not hold video: use video=false, "
                "or labels=window."
            )
        if cfg.variant == "risk_gated" and cfg.query_budget is not None:
            raise DaggerRunError(
                f"query_budget={cfg.query_budget} counts labelled states, and with labels=expert_plan each costs "
                "H expert queries: leave query_budget unset, or use labels=window."
            )
        plan_horizon(cfg)  # raises for a one-step learner
    if cfg.variant == "human_gated" and cfg.n_envs != 1:
        raise DaggerRunError(
            f"variant=human_gated: a person drives one env at a time; set n_envs=1 (got {cfg.n_envs})."
        )
    if cfg.variant == "risk_gated":
        learner_type = getattr(getattr(cfg.policy, "learner", None), "type", None) or cfg.policy.type
        if learner_type != "rh_diffusion":
            raise DaggerRunError(
                f"variant=risk_gated measures the disagreement of sampled action chunks, which needs a stochastic "
                f"learner whose predict_action_chunk takes observation histories: policy.learner.type=rh_diffusion "
                f"(got {learner_type!r}); or use variant=hg_dagger."
            )
        if not (cfg.risk_threshold >= 0 and np.isfinite(cfg.risk_threshold)):
            raise DaggerRunError(f"risk_threshold must be a finite value >= 0, got {cfg.risk_threshold}.")
        if cfg.risk_samples < 2:
            raise DaggerRunError(
                f"risk_samples must be >= 2 (a std needs two samples), got {cfg.risk_samples}."
            )
        if cfg.risk_hold is not None and cfg.risk_hold < 2:
            raise DaggerRunError(
                f"risk_hold must be >= 2 (episodes of one frame cannot be stored), got {cfg.risk_hold}."
            )
        if cfg.query_budget is not None and cfg.query_budget < 0:
            raise DaggerRunError(f"query_budget must be >= 0 or None, got {cfg.query_budget}.")
    if not cfg.hg_threshold > 0:
        raise DaggerRunError(f"hg_threshold must be > 0, got {cfg.hg_threshold}.")
    if cfg.student not in ("full", "proprio"):
        raise DaggerRunError(f"student must be full or proprio, got {cfg.student!r}.")
    if cfg.student == "proprio" and getattr(cfg.env, "obs_type", None) != "pixels_agent_pos":
        raise DaggerRunError(
            f"student=proprio hides the task state (object and goal), so the student needs a camera; got "
            f"env.obs_type={getattr(cfg.env, 'obs_type', None)!r}: add env.obs_type=pixels_agent_pos."
        )
    if not (cfg.state_noise >= 0 and np.isfinite(cfg.state_noise)):
        raise DaggerRunError(f"state_noise must be a finite std >= 0, got {cfg.state_noise}.")
    parse_schedule(cfg.beta, rounds=cfg.rounds).betas(cfg.rounds)  # raises ScheduleError early


def _paths(cfg: DaggerRunConfig) -> dict[str, Path]:
    out = Path(cfg.out)
    return {
        "out": out,
        "root": Path(cfg.root) if cfg.root else out / "dataset",
        "rounds": out / "rounds.json",
        "curve": out / "learning_curve.png",
        "ckpt": out / "checkpoints",
        "train": out / "train",
    }


def read_rounds(out: str | Path) -> list[dict]:
    """The records of ``out/rounds.json`` (empty when absent)."""
    path = Path(out) / "rounds.json"
    return json.loads(path.read_text())["rounds"] if path.exists() else []


def _make_envs(env_cfg, n: int, need_expert: bool = True, need_plan: bool = False) -> list:
    import gymnasium as gym

    envs = [gym.make(env_cfg.gym_id, disable_env_checker=True, **env_cfg.gym_kwargs) for _ in range(n)]
    if not need_expert:
        return envs
    for attr, why in (
        ("expert_action", "DAgger needs a queryable expert"),
        ("expert_plan", "labels=expert_plan needs an expert that plans on a copy of the simulator (env=fetch, "
         "env=obstacle), or use labels=window"),
    )[: 2 if need_plan else 1]:  # fmt: skip
        try:
            envs[0].get_wrapper_attr(attr)
        except AttributeError:
            for e in envs:
                e.close()
            raise DaggerRunError(
                f"env {env_cfg.type!r} task {env_cfg.task!r} has no {attr}(); {why}."
            ) from None
    return envs


@contextmanager
def _argv(argv: list[str]):
    saved = sys.argv
    sys.argv = argv
    try:
        yield
    finally:
        sys.argv = saved


def _policy_for_training(cfg: DaggerRunConfig, prev_ckpt: Path | None, round_index: int) -> PreTrainedConfig:
    import copy

    if prev_ckpt is not None and cfg.warm_start:
        policy = PreTrainedConfig.from_pretrained(prev_ckpt)
        policy.pretrained_path = prev_ckpt
    else:
        policy = copy.deepcopy(cfg.policy)
        policy.pretrained_path = None
    policy.device = cfg.device
    policy.push_to_hub = False
    if cfg.lr is not None:
        _set_lr(policy, cfg.lr)
    return policy


def _set_lr(policy: PreTrainedConfig, lr: float) -> None:
    target = getattr(policy, "learner", None) or policy
    if not hasattr(target, "optimizer_lr"):
        raise DaggerRunError(
            f"lr= is not supported for policy type {target.type!r} (it has no optimizer_lr)."
        )
    target.optimizer_lr = lr


def train_round(
    cfg: DaggerRunConfig, *, root: Path, train_dir: Path, prev_ckpt: Path | None, round_index: int
) -> Path:
    """Train on the whole dataset with LeRobot's own loop; returns the new ``pretrained_model`` folder.

    Runs ``lerobot.scripts.lerobot_train.train`` in this process (exactly what ``lerobot-train`` runs, without a
    new interpreter per round: no re-import of torch and the plugins), or, with ``fast_data`` (default auto) and a
    dataset that fits in memory, ``lerobot_embodied.fast_data.fast_train`` (the same config, sampler, step and
    checkpoint writer with in-memory batches: LeRobotDataset item access otherwise dominates a small learner's step).
    """
    from lerobot.configs.default import DatasetConfig, WandBConfig
    from lerobot.configs.train import TrainPipelineConfig
    from lerobot.scripts.lerobot_train import train

    if train_dir.exists():  # an interrupted training of this round: start it again
        shutil.rmtree(train_dir)
    train_dir.parent.mkdir(parents=True, exist_ok=True)
    policy = _policy_for_training(cfg, prev_ckpt, round_index)
    tcfg = TrainPipelineConfig(
        dataset=DatasetConfig(repo_id=cfg.repo_id, root=str(root), video_backend="pyav"),
        policy=policy,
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
    if cfg.launcher == "accelerate":
        return _train_round_launched(cfg, tcfg, train_dir, round_index)
    lerobot_logger = logging.getLogger()
    level = lerobot_logger.level
    # validate() re-reads sys.argv for --policy.path; show it a bare lerobot-train command line.
    trainer = train
    if cfg.fast_data != "false":
        from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

        from lerobot_embodied.fast_data import fast_path_blockers, fast_train, in_memory_blockers

        from .aggregate import EXPERT_PLAN

        meta = LeRobotDatasetMetadata(tcfg.dataset.repo_id, root=tcfg.dataset.root)
        blockers = fast_path_blockers(tcfg) + in_memory_blockers(meta.features, meta.total_frames)
        if not blockers:
            keep = cfg.warm_start and cfg.warm_start_stats == "fixed"
            plan = EXPERT_PLAN if cfg.labels == "expert_plan" else None
            trainer = functools.partial(fast_train, keep_pretrained_stats=keep, action_plan=plan)
        elif cfg.labels == "expert_plan":
            raise DaggerRunError(
                f"labels=expert_plan trains on the stored plans through the in-memory data path, which this run "
                f"cannot use ({'; '.join(blockers)}): remove that, or use labels=window."
            )
        elif cfg.warm_start and cfg.warm_start_stats == "fixed":
            raise DaggerRunError(
                "warm_start_stats=fixed needs the in-memory data path, which this dataset cannot use (video, "
                "image augmentation, wandb or PEFT): use warm_start_stats=refit."
            )
        elif cfg.fast_data == "true":
            raise DaggerRunError(
                "fast_data=true needs a dataset held in memory (no video, no image augmentation) and no wandb/PEFT; "
                "use fast_data=auto."
            )
    with _argv(["lerobot-train"]):
        try:
            trainer(tcfg)
        finally:
            lerobot_logger.setLevel(level)
    last = train_dir / "checkpoints" / "last" / "pretrained_model"
    if not last.exists():
        raise DaggerRunError(f"training of round {round_index} wrote no checkpoint at {last}.")
    return last


def _train_round_launched(cfg: DaggerRunConfig, tcfg, train_dir: Path, round_index: int) -> Path:
    """A round's training as ``num_processes`` DDP ranks of lerobot-train (``launcher=accelerate``).

    The round's ``TrainPipelineConfig`` is written as JSON next to ``train_dir`` (draccus, the format of
    lerobot-train's own ``train_config.json``) and handed to ``lerobot.scripts.lerobot_train --config_path=...``
    under the launcher ``lerobot train launcher=accelerate`` uses (:func:`lerobot_embodied.cli.launch_command`);
    LeRobot's Accelerator wraps the policy in DDP and rank 0 writes the checkpoint.
    """
    import subprocess
    import sys

    import draccus
    import torch

    from lerobot_embodied.cli import launch_command

    config_path = train_dir.parent / f"round_{round_index}_train_config.json"
    with open(config_path, "w") as f, draccus.config_type("json"):  # as TrainPipelineConfig saves itself
        draccus.dump(tcfg, f, indent=2)
    cmd = launch_command([f"--config_path={config_path}"], cfg.num_processes, gpus=torch.cuda.device_count())
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    proc = subprocess.run(cmd, env=env, stdout=sys.stdout, stderr=sys.stderr)
    last = train_dir / "checkpoints" / "last" / "pretrained_model"
    if proc.returncode != 0 or not last.exists():
        raise DaggerRunError(
            f"round {round_index}: {cfg.num_processes}-process training exited with status {proc.returncode} "
            f"and wrote {'no' if not last.exists() else 'a'} checkpoint at {last} (command: {' '.join(cmd)})."
        )
    return last


def _install_checkpoint(src: Path, dst: Path) -> None:
    """Copy ``src`` to ``dst`` (``.../round_<i>/pretrained_model``) so that ``dst`` appears complete or not at all."""
    dst.parent.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.parent.parent / f".{dst.parent.name}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    shutil.copytree(src, tmp / "pretrained_model")
    swap_in(tmp, dst.parent, old=dst.parent.parent / f".{dst.parent.name}.old")


def _gate(cfg: DaggerRunConfig, round_index: int, human: TeleopExpert | None = None) -> Gate:
    """The expert gate of a round (round 0 is always pure expert demonstrations: the person's, when human-gated)."""
    if cfg.variant == "human_gated":
        fps = float(cfg.env.fps) if cfg.realtime else None
        return Gate("human", teleop=human, always=round_index == 0, fps=fps)
    learner = getattr(cfg.policy, "learner", None) or cfg.policy
    if round_index == 0:
        return Gate("beta")
    if cfg.variant == "dagger":
        chunk = int(getattr(learner, "n_action_steps", 1) or 1) if cfg.mixing == "per_chunk" else 1
        return Gate("beta", chunk=chunk)
    if cfg.variant == "hg_dagger":
        return Gate("hg", cfg.hg_threshold)
    hold = cfg.risk_hold if cfg.risk_hold is not None else max(2, int(learner.n_action_steps))
    return Gate("risk", cfg.risk_threshold, samples=cfg.risk_samples, hold=hold, budget=cfg.query_budget)


def student_view(cfg: DaggerRunConfig, rngs: list[np.random.Generator]) -> StudentView | None:
    """The learner's view of the env for ``cfg`` (None: the raw observation); ``rngs`` seed the state noise."""
    if cfg.student == "full" and cfg.state_noise == 0:
        return None
    return StudentView(drop_env_state=cfg.student == "proprio", state_noise=cfg.state_noise, rngs=rngs)


def first_eval_seed(cfg: DaggerRunConfig) -> int:
    """The first evaluation seed: ``eval_seed``, or ``1_000_000 + seed`` (clear of the collection seeds)."""
    return cfg.eval_seed if cfg.eval_seed is not None else 1_000_000 + cfg.seed


def evaluate(cfg: DaggerRunConfig, ckpt: Path, envs: list) -> list[bool]:
    """Success of the learner at ``ckpt`` alone (beta = 0) on seeds ``eval_seed + j``, j < eval_episodes."""
    from lerobot.utils.random_utils import set_seed

    bundle = load_learner(str(ckpt), cfg.env, device=cfg.device)
    first = first_eval_seed(cfg)
    set_seed(first)
    successes: list[bool] = []
    for start in range(0, cfg.eval_episodes, cfg.n_envs):
        seeds = [first + j for j in range(start, min(cfg.eval_episodes, start + cfg.n_envs))]
        rngs = [np.random.default_rng([cfg.seed, 7, s]) for s in seeds]
        view = student_view(cfg, [np.random.default_rng([cfg.seed, 7, s, 1]) for s in seeds])
        results, _ = run_batch(envs, seeds, env_cfg=cfg.env, learner=bundle, beta=0.0, rngs=rngs, view=view)
        successes.extend(r.success for r in results)
    return successes


def eval_floor(cfg: DaggerRunConfig) -> list[bool] | None:
    """Do-nothing success on the evaluation seeds (``eval_seed + j``), or None for an env type without a floor."""
    from lerobot_env_embodied import do_nothing_floor

    from lerobot_embodied.floors import SUITE_ENV_TYPES

    if cfg.env.type not in SUITE_ENV_TYPES:
        return None
    first = first_eval_seed(cfg)
    return do_nothing_floor(cfg.env, [first + j for j in range(cfg.eval_episodes)])


def collect_round(
    cfg: DaggerRunConfig,
    round_index: int,
    beta: float,
    *,
    envs: list,
    writer,
    done_seeds: set[int],
    learner,
    human: TeleopExpert | None = None,
) -> dict:
    """Collect the episodes of one round not yet in the dataset; each is written as soon as it ends."""
    n_episodes = (cfg.demo_episodes or cfg.episodes_per_round) if round_index == 0 else cfg.episodes_per_round
    todo = [episode_seed(cfg, round_index, j) for j in range(n_episodes)]
    todo = [s for s in todo if s not in done_seeds]
    gate = _gate(cfg, round_index, human)
    acc = {
        "episodes": 0,
        "frames": 0,
        "expert_labels": 0,
        "expert_executed": 0,
        "expert_queries": 0,
        "takeovers": 0,
        "successes": [],
    }
    timing = {"expert_query": 0.0, "learner_inference": 0.0, "human": 0.0}
    for start in range(0, len(todo), cfg.n_envs):
        seeds = todo[start : start + cfg.n_envs]
        rngs = [np.random.default_rng([cfg.seed, round_index, s]) for s in seeds]
        results, t = run_batch(
            envs,
            seeds,
            env_cfg=cfg.env,
            learner=learner,
            beta=beta,
            rngs=rngs,
            gate=gate,
            record={
                "round": round_index,
                "beta": beta,
                "labeler": HUMAN_LABELER if human else EXPERT_LABELER,
            },
            features=writer.features,
            view=student_view(cfg, [np.random.default_rng([cfg.seed, round_index, s, 1]) for s in seeds]),
            plan_horizon=plan_horizon(cfg),
        )
        timing["expert_query"] += t["expert_s"]
        timing["learner_inference"] += t["learner_s"]
        timing["human"] += t["human_s"]
        for res in results:
            # One episode (DAgger) or the takeovers of one rollout (HG-DAgger), durable together. Single-frame
            # takeovers are not aggregated: LeRobot 0.6.1's per-episode stats are bool/int for a 1-frame episode but
            # float for longer ones, and mixing both in one metadata write session fails its parquet schema check.
            # Their expert queries still count as spent labels.
            segments = [seg for seg in res.segments if len(seg) >= 2]
            if segments:
                writer.write_episodes(segments)
                acc["frames"] += sum(len(seg) for seg in segments)
            acc["episodes"] += 1
            acc["expert_labels"] += res.expert_labels
            acc["expert_queries"] += res.expert_queries
            acc["expert_executed"] += res.expert_executed
            acc["takeovers"] += res.takeovers
            acc["successes"].append(res.success)
            res.segments = []
    acc["timing"] = timing
    return acc


def _round_counts_from_dataset(root: Path, round_index: int) -> dict:
    """Frames / labels / executed-by-expert of a round as stored (used for episodes written before a resume)."""
    from .aggregate import read_provenance

    prov = read_provenance(root)
    m = prov["round"] == round_index
    return {
        "frames": int(m.sum()),
        "expert_executed": int((prov["intervention"][m]).sum()) if m.any() else 0,
        "episodes": len(np.unique(prov["episode_index"][m])) if m.any() else 0,
    }


def run_dagger(cfg: DaggerRunConfig, *, on_round=None, teleop=None, backend=None) -> list[dict]:
    """Run (or, with ``cfg.resume``, continue) DAgger; returns the ``rounds.json`` records.

    Args:
        cfg: the run's options (:class:`DaggerRunConfig`).
        on_round: optional callback ``on_round(record_dict)`` after each completed round.
        teleop: ``variant=human_gated``: a LeRobot ``Teleoperator`` instance to use instead of building one from
            ``cfg.teleop``.
        backend: a :class:`lerobot_embodied.rollouts.backends.BackendOptions` naming ``serial`` or ``ray``: the
            collection episodes run one by one on that backend (:mod:`lerobot_embodied.dagger.parallel`); None:
            in this process, ``n_envs`` at a time.

    Raises:
        DaggerRunError: bad options; ``out`` already holds a run and ``resume`` is false.
        ExpertError: the expert raised or answered a wrong-shaped / non-finite action (completed episodes kept).
    """
    from lerobot_embodied_eval.intervals import proportion_ci

    from .aggregate import AggregateWriter, dagger_features, episodes_per_round
    from .plots import plot_learning_curve

    _validate(cfg)
    if backend is not None and backend.kind is not None:  # rollout backends (lerobot_embodied.rollouts)
        from .parallel import check_backend

        check_backend(cfg)
    p = _paths(cfg)
    records = read_rounds(p["out"])
    recorded = check_resume(cfg, p["rounds"]) if cfg.resume else None
    started = p["rounds"].exists() or p["ckpt"].exists()
    if started and not cfg.resume:
        raise DaggerRunError(
            f"{str(p['out'])!r} already holds a DAgger run (rounds.json / checkpoints); pass resume=true "
            f"to continue it from its last completed round, or choose another out= (and root=)."
        )
    if not started and p["root"].exists() and not cfg.resume:
        raise DaggerRunError(
            f"root {str(p['root'])!r} already exists and no DAgger run in {str(p['out'])!r} wrote it (no rounds.json); "
            "DAgger builds its own aggregate dataset: choose a new root= (or leave it out), or move that folder away."
        )
    if not started:  # a new run: never into a folder of the user's (a DAgger run is known by its rounds.json)
        from lerobot_embodied.durable import check_output_folder, claim

        check_output_folder(p["out"], "dagger", hint="out=NEW_DIR")
        claim(p["out"], "dagger")
    p["out"].mkdir(parents=True, exist_ok=True)
    run_config = recorded if recorded is not None else _config_summary(cfg)  # round 0's, kept verbatim
    if not p["rounds"].exists():
        atomic_write_json(p["rounds"], {"config": run_config, "rounds": []})
    schedule = parse_schedule(cfg.beta, rounds=cfg.rounds)
    writer = AggregateWriter(
        root=p["root"],
        repo_id=cfg.repo_id,
        fps=cfg.env.fps,
        features=dagger_features(cfg.env, student=cfg.student, plan_horizon=plan_horizon(cfg)),
        video=cfg.video,
    )
    human = None
    owns_teleop = False  # a teleoperator this run builds is closed by it; one passed in stays the caller's
    if cfg.variant == "human_gated":
        if teleop is None:
            if cfg.teleop is None:
                raise DaggerRunError(
                    "variant=human_gated needs a teleoperator: teleop.type=keyboard_ee (or gamepad, a leader arm...)."
                )
            from lerobot.teleoperators.utils import make_teleoperator_from_config

            teleop, owns_teleop = make_teleoperator_from_config(cfg.teleop), True
        human = TeleopExpert(
            teleop, keys=cfg.teleop_keys, scale=cfg.teleop_scale or 1.0, offset=cfg.teleop_offset
        )
    envs = _make_envs(cfg.env, cfg.n_envs, need_expert=human is None, need_plan=cfg.labels == "expert_plan")
    pool = None  # a rollout backend for the collection episodes (backend=serial|ray)
    try:
        if backend is not None and backend.kind is not None:
            from lerobot_embodied.rollouts.backends import open_backend

            pool = open_backend(backend, cfg.env, device=cfg.device)
        floor: list[bool] | None = (
            None  # the evaluation seeds' do-nothing floor, computed once when first needed
        )
        for r in range(len(records), cfg.rounds + 1):
            beta = schedule(r)
            t_round = time.perf_counter()
            done = episodes_per_round(p["root"]).get(r, [])
            prev_ckpt = p["ckpt"] / f"round_{r - 1}" / "pretrained_model" if r > 0 else None
            if done:
                log.info("round %d: %d episodes already in the dataset, collecting the rest", r, len(done))
            before = _round_counts_from_dataset(p["root"], r) if done else None
            if pool is not None:  # the workers load the learner (shipped from prev_ckpt) themselves
                from .parallel import collect_round_on

                acc = collect_round_on(pool, cfg, r, beta, writer=writer, done_seeds=set(done),
                                       learner_path=str(prev_ckpt) if r > 0 else None, gate=_gate(cfg, r))  # fmt: skip
            else:
                learner = None if r == 0 else load_learner(str(prev_ckpt), cfg.env, device=cfg.device)
                acc = collect_round(
                    cfg, r, beta, envs=envs, writer=writer, done_seeds=set(done), learner=learner, human=human
                )
            t_collect = time.perf_counter() - t_round
            ckpt = p["ckpt"] / f"round_{r}" / "pretrained_model"
            t0 = time.perf_counter()
            if not ckpt.exists():
                last = train_round(cfg, root=p["root"], train_dir=p["train"] / f"round_{r}", prev_ckpt=prev_ckpt,
                                   round_index=r)  # fmt: skip
                _install_checkpoint(last, ckpt)
            t_train = time.perf_counter() - t0
            t0 = time.perf_counter()
            successes = evaluate(cfg, ckpt, envs)
            t_eval = time.perf_counter() - t0
            if floor is None:
                floor = eval_floor(cfg) or []
            beyond = sum(1 for ok, z in zip(successes, floor) if ok and not z) if floor else None
            ci = proportion_ci(sum(successes), len(successes), method="wilson", level=cfg.level)
            stored = _round_counts_from_dataset(p["root"], r)
            from .aggregate import read_provenance

            total_labels = int(read_provenance(p["root"])["round"].size)
            round_labels = stored["frames"]  # every stored frame carries an expert label
            per_label = plan_horizon(cfg) or 1  # expert queries one label costs (H with labels=expert_plan)
            # queried, stored or not (episodes stored before a resume: their frames, times per_label)
            spent = (before["frames"] * per_label if before else 0) + acc["expert_queries"]
            spent_before = (
                records[-1].get("expert_labels_spent_total", records[-1]["expert_labels_total"])
                if records
                else 0
            )  # a rounds.json from before this field: its stored labels are the best known count
            rec = RoundRecord(
                round=r,
                beta=beta,
                variant=cfg.variant if r > 0 else "expert_demos",
                episodes=(before["episodes"] if before else 0) + acc["episodes"],
                frames=round_labels,
                expert_labels=round_labels,
                expert_labels_total=total_labels,
                expert_labels_spent=spent,
                expert_labels_spent_total=int(spent_before) + spent,
                queries_per_label=per_label,
                expert_executed=stored["expert_executed"],
                takeovers=acc["takeovers"],
                rollout_success_rate=float(np.mean(acc["successes"])) if acc["successes"] else None,
                success_rate=ci.estimate,
                ci_low=ci.low,
                ci_high=ci.high,
                ci_method=f"wilson {cfg.level:g}",
                eval_episodes=len(successes),
                eval_successes=[bool(s) for s in successes],
                checkpoint=str(ckpt),
                seconds={
                    "collect": round(t_collect, 3),
                    "train": round(t_train, 3),
                    "eval": round(t_eval, 3),
                    "expert_query": round(acc["timing"]["expert_query"], 3),
                    "learner_inference": round(acc["timing"]["learner_inference"], 3),
                    "human": round(acc["timing"]["human"], 3),
                },
                floor=sum(floor) if floor else None,
                beyond_floor=beyond,
            )
            records.append(asdict(rec))
            atomic_write_json(p["rounds"], {"config": run_config, "rounds": records})
            plot_learning_curve(records, p["curve"], title=f"DAgger on {cfg.env.type}/{cfg.env.task}",
                                floor=sum(floor) / len(floor) if floor else None)  # fmt: skip
            log.info(
                "round %d: beta=%.3f labels=%d success=%.3f [%.3f, %.3f]%s",
                r, beta, total_labels, ci.estimate, ci.low, ci.high,
                f"; do-nothing floor {sum(floor)}/{len(floor)}, beyond it {beyond}/{len(floor) - sum(floor)}"
                if floor else "",
            )  # fmt: skip
            if on_round is not None:
                on_round(records[-1])
    finally:
        if pool is not None:
            pool.close()
        for e in envs:
            e.close()
        if owns_teleop:
            human.close()
    return records


#: Learner config fields that do not define the run (where it runs, where it would be pushed).
_NOT_RUN_DEFINING = frozenset(
    {"device", "push_to_hub", "pretrained_path", "repo_id", "private", "tags", "license", "use_amp",
     "input_features", "output_features"}
)  # fmt: skip


def _learner_config(cfg: DaggerRunConfig) -> dict:
    """The learner's config fields as JSON values, without those in :data:`_NOT_RUN_DEFINING`."""
    learner = getattr(cfg.policy, "learner", None) or cfg.policy
    fields = asdict(learner) if is_dataclass(learner) else {}
    fields = {k: v for k, v in fields.items() if k not in _NOT_RUN_DEFINING}
    return json.loads(json.dumps(fields, default=str))


def run_identity(config: dict) -> dict:
    """The run-defining part of a ``rounds.json`` ``config``: everything but ``rounds`` (a resume may add rounds)."""
    return {k: v for k, v in config.items() if k != "rounds"}


def check_resume(cfg: DaggerRunConfig, rounds_path: Path) -> dict | None:
    """Refuse a ``resume=true`` whose run-defining arguments differ from the run recorded at ``rounds_path``.

    Returns the recorded ``config`` (None when there is no ``rounds.json`` or it predates recorded configs). Keys
    the recorded config lacks (written by an older version) are not compared.

    Raises:
        DaggerRunError: naming every differing key with its recorded and current value, or a recorded round whose
            beta the current schedule would change, or an unreadable ``rounds.json``.
    """
    from lerobot_embodied_eval.identity import describe_differences, differing_keys

    if not rounds_path.is_file():
        return None
    try:
        data = json.loads(rounds_path.read_text())
        recorded, rounds = data.get("config"), data["rounds"]
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        raise DaggerRunError(
            f"{str(rounds_path)!r} is not a readable rounds.json ({e}); it cannot be resumed: choose a new out=."
        ) from None
    if not isinstance(recorded, dict):
        return None
    old = run_identity(recorded)
    new = {k: v for k, v in run_identity(_config_summary(cfg)).items() if k in old}
    if differing_keys(old, new):
        raise DaggerRunError(
            f"resume=true: {str(rounds_path.parent)!r} holds a different DAgger run ({describe_differences(old, new)}); "
            "pass the recorded values to continue it, or a new out= (and root=) for a new run."
        )
    schedule = parse_schedule(cfg.beta, rounds=cfg.rounds)
    for rec in rounds:
        r, beta = int(rec["round"]), rec.get("beta")
        if r <= cfg.rounds and beta is not None and not np.isclose(schedule(r), beta):
            raise DaggerRunError(
                f"resume=true: beta={cfg.beta!r} with rounds={cfg.rounds} gives round {r} beta {schedule(r):.4g}, "
                f"but it ran with {beta:.4g}; keep rounds={recorded.get('rounds')} or use a schedule that does not "
                "depend on the number of rounds (constant:C, exp:D or a list)."
            )
    return recorded


def _config_summary(cfg: DaggerRunConfig) -> dict:
    policy = cfg.policy
    learner = getattr(policy, "learner", None)
    return {
        "env": {"type": cfg.env.type, "task": getattr(cfg.env, "task", None)},
        "policy_type": policy.type,
        "learner_type": learner.type if learner is not None else policy.type,
        "rounds": cfg.rounds,
        "episodes_per_round": cfg.episodes_per_round,
        "demo_episodes": cfg.demo_episodes or cfg.episodes_per_round,
        "beta": cfg.beta,
        "variant": cfg.variant,
        "mixing": cfg.mixing,
        "labels": cfg.labels,
        "risk": (
            {
                "threshold": cfg.risk_threshold,
                "samples": cfg.risk_samples,
                "hold": cfg.risk_hold,
                "query_budget": cfg.query_budget,
            }
            if cfg.variant == "risk_gated"
            else None
        ),
        "teleop": cfg.teleop.type if cfg.teleop is not None else None,
        "student": cfg.student,
        "state_noise": cfg.state_noise,
        "randomize": asdict(cfg.env.randomize) if is_dataclass(getattr(cfg.env, "randomize", None)) else None,
        "steps_per_round": cfg.steps_per_round,
        "warm_start": cfg.warm_start,
        "warm_start_stats": cfg.warm_start_stats,
        "eval_episodes": cfg.eval_episodes,
        "eval_seed": first_eval_seed(cfg),
        "batch_size": cfg.batch_size,
        "lr": cfg.lr,
        "learner": _learner_config(cfg),
        "seed": cfg.seed,
    }
