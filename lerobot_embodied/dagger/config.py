"""The options of a DAgger run (``lerobot dagger key=value ...``): :class:`DaggerRunConfig`, checked when built.

Every option is a field with its comment (``lerobot dagger --help`` lists them). A value that cannot work raises
:class:`DaggerRunError` naming the value and the fix from ``__post_init__``, so no run starts on one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
from lerobot.teleoperators.config import TeleoperatorConfig

from lerobot_embodied import seeds
from lerobot_embodied.training import option_problem

from .schedules import parse_schedule
from .teleop import DEFAULT_KEYS

VARIANTS = ("dagger", "hg_dagger", "risk_gated", "human_gated")
MIXINGS = ("per_step", "per_chunk")
LABELS = ("window", "expert_plan")


class DaggerRunError(ValueError):
    """A DAgger run that cannot start or continue as configured; the message says what to change."""


@dataclass(kw_only=True)
class DaggerRunConfig:
    """Options of ``lerobot dagger`` / :func:`~lerobot_embodied.dagger.loop.run_dagger`, checked when built.

    Derived values are properties: :attr:`learner`, :attr:`plan_horizon`, :attr:`first_eval_seed`; a round's
    episode seeds come from :meth:`episode_seeds`.
    """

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
    # each round, as in Ross et al. 2011).
    warm_start: bool = False
    # Warm start: the normalization of the fine-tuned rounds. `refit` (LeRobot's fine-tuning: the new aggregate's
    # statistics installed under weights trained on the old ones) or `fixed` (round 0's statistics kept for every
    # round, as lerobot-train keeps a checkpoint's on resume; needs the in-memory data path, fast_data=auto/true).
    warm_start_stats: str = "refit"
    # Evaluation episodes per round (learner alone, seeds eval_seed + j, the same every round).
    eval_episodes: int = 20
    # First evaluation seed (default: the `evaluation` range of training seed `seed`, 10_000_000 * seed + 1_000_000;
    # lerobot_embodied.seeds). A value whose episodes overlap this run's demos or collection seeds is refused.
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
    # Training seed (0..199): it owns the env seeds [10_000_000 * seed, 10_000_000 * (seed + 1)) (lerobot_embodied.seeds):
    # round 0's demo j is reset with 10_000_000 * seed + j, episode j of round i >= 1 with
    # 10_000_000 * seed + 100_000 * i + j, so two training seeds share no episode; training uses seed + i.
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

    def __post_init__(self) -> None:
        self._validate()

    @property
    def learner(self) -> PreTrainedConfig:
        """The config of the policy each round trains: the ``dagger`` wrapper's learner, or the bare policy."""
        return getattr(self.policy, "learner", None) or self.policy

    @property
    def plan_horizon(self) -> int:
        """H of ``labels=expert_plan``: the steps of the learner's action window at or after the frame
        (``max(action_delta_indices) + 1``); 0 for ``labels=window``.

        Raises:
            DaggerRunError: ``labels=expert_plan`` with a learner that predicts one action (no window, or H = 1):
                its plan would be its label, exactly ``labels=window``.
        """
        if self.labels != "expert_plan":
            return 0
        deltas = self.learner.action_delta_indices
        horizon = max(deltas) + 1 if deltas else 1
        if horizon < 2:
            raise DaggerRunError(
                f"labels=expert_plan trains a chunk toward the expert's plan, but learner {self.learner.type!r} "
                f"predicts one action per state (action_delta_indices={deltas}), where a plan is its label: use "
                "labels=window, or a chunked learner (e.g. policy.learner.horizon=16)."
            )
        return int(horizon)

    @property
    def first_eval_seed(self) -> int:
        """The first evaluation seed: ``eval_seed``, or the training seed's ``evaluation`` range
        (``10_000_000 * seed + 1_000_000``, :mod:`lerobot_embodied.seeds`)."""
        return self.eval_seed if self.eval_seed is not None else seeds.EVALUATION.first(self.seed)

    def seed_ranges(self) -> dict[str, range]:
        """This run's env-seed ranges by name (round 0's demos, every round's collection, the evaluation)."""
        return seeds.dagger_ranges(self.seed, demos=self.demo_episodes or self.episodes_per_round, rounds=self.rounds,
                                   per_round=self.episodes_per_round, eval_episodes=self.eval_episodes,
                                   eval_seed=self.eval_seed)  # fmt: skip

    def episode_seed(self, round_index: int, j: int) -> int:
        """Reset seed of episode ``j`` of round ``round_index``: the ``demos`` range of the training seed in round
        0, its ``dagger round i`` range after (``10_000_000 * seed + 100_000 * round_index + j``)."""
        rng = seeds.DEMOS if round_index == 0 else seeds.collection(round_index)
        return int(rng.first(self.seed) + j)

    def episode_seeds(self, round_index: int) -> list[int]:
        """The reset seeds of a round's episodes (round 0: ``demo_episodes`` of them, else ``episodes_per_round``)."""
        n = (self.demo_episodes or self.episodes_per_round) if round_index == 0 else self.episodes_per_round
        return [self.episode_seed(round_index, j) for j in range(n)]

    def _validate(self) -> None:
        if self.env is None:
            raise DaggerRunError("dagger needs an env, e.g. env=fetch env.task=FetchPush-v4.")
        if self.policy is None:
            raise DaggerRunError(
                "dagger needs a learner, e.g. policy.learner.type=rh_diffusion (or policy=<type> to train it bare)."
            )
        for name in ("rounds",):
            if getattr(self, name) < 0:
                raise DaggerRunError(f"{name} must be >= 0, got {getattr(self, name)}.")
        for name in ("episodes_per_round", "steps_per_round", "batch_size", "eval_episodes", "n_envs"):
            if getattr(self, name) < 1:
                raise DaggerRunError(f"{name} must be >= 1, got {getattr(self, name)}.")
        if self.demo_episodes is not None and self.demo_episodes < 1:
            raise DaggerRunError(f"demo_episodes must be >= 1, got {self.demo_episodes}.")
        if self.eval_seed is not None and self.eval_seed < 0:
            raise DaggerRunError(f"eval_seed must be >= 0, got {self.eval_seed}.")
        try:  # every range fits its slot (seed, rounds, episodes) and none overlaps another
            seeds.check_disjoint(self.seed_ranges())
        except seeds.SeedRangeError as e:
            raise DaggerRunError(str(e)) from None
        problem = option_problem(
            fast_data=self.fast_data, launcher=self.launcher, num_processes=self.num_processes
        )
        if problem is not None:
            raise DaggerRunError(problem)
        if self.warm_start_stats not in ("refit", "fixed"):
            raise DaggerRunError(f"warm_start_stats must be refit or fixed, got {self.warm_start_stats!r}.")
        if self.warm_start_stats == "fixed" and self.fast_data == "false":
            raise DaggerRunError(
                "warm_start_stats=fixed keeps round 0's statistics through the suite's data path; lerobot-train "
                "(fast_data=false) installs the dataset's: use fast_data=auto, or warm_start_stats=refit."
            )
        if self.launcher == "accelerate":
            for bad, why in (
                (self.fast_data == "true", "fast_data=true (the in-memory path trains in one process): drop it"),
                (self.labels == "expert_plan", "labels=expert_plan (it trains through the in-memory path): use labels=window"),
                (self.warm_start and self.warm_start_stats == "fixed",
                 "warm_start_stats=fixed (kept through the in-memory path): use warm_start_stats=refit"),
            ):  # fmt: skip
                if bad:
                    raise DaggerRunError(
                        f"launcher=accelerate runs lerobot-train's own data path; it cannot do {why}."
                    )
        if self.mixing not in MIXINGS:
            raise DaggerRunError(f"mixing must be one of {', '.join(MIXINGS)}, got {self.mixing!r}.")
        if self.mixing == "per_chunk" and self.variant != "dagger":
            raise DaggerRunError(
                f"mixing=per_chunk decides DAgger's beta coins; variant={self.variant} gates the expert its own way: "
                "use variant=dagger, or leave mixing at per_step."
            )
        if self.variant not in VARIANTS:
            raise DaggerRunError(f"variant must be one of {', '.join(VARIANTS)}, got {self.variant!r}.")
        if self.labels not in LABELS:
            raise DaggerRunError(f"labels must be one of {', '.join(LABELS)}, got {self.labels!r}.")
        if self.labels == "expert_plan":
            if self.variant == "human_gated":
                raise DaggerRunError(
                    "labels=expert_plan rolls the expert out on a copy of the simulator; a person at a teleoperator "
                    "cannot plan that way: use labels=window with variant=human_gated."
                )
            if self.fast_data == "false":
                raise DaggerRunError(
                    "labels=expert_plan trains on the stored plans through the suite's in-memory data path; "
                    "lerobot-train (fast_data=false) reads LeRobot's action window: use fast_data=auto, or labels=window."
                )
            if self.video:
                raise DaggerRunError(
                    "labels=expert_plan needs the in-memory data path, which does not hold video: use video=false, "
                    "or labels=window."
                )
            if self.variant == "risk_gated" and self.query_budget is not None:
                raise DaggerRunError(
                    f"query_budget={self.query_budget} counts labelled states, and with labels=expert_plan each costs "
                    "H expert queries: leave query_budget unset, or use labels=window."
                )
            _ = self.plan_horizon  # raises for a one-step learner
        if self.variant == "human_gated" and self.n_envs != 1:
            raise DaggerRunError(
                f"variant=human_gated: a person drives one env at a time; set n_envs=1 (got {self.n_envs})."
            )
        if self.variant == "risk_gated":
            learner_type = self.learner.type
            if learner_type != "rh_diffusion":
                raise DaggerRunError(
                    f"variant=risk_gated measures the disagreement of sampled action chunks, which needs a stochastic "
                    f"learner whose predict_action_chunk takes observation histories: policy.learner.type=rh_diffusion "
                    f"(got {learner_type!r}); or use variant=hg_dagger."
                )
            if not (self.risk_threshold >= 0 and np.isfinite(self.risk_threshold)):
                raise DaggerRunError(
                    f"risk_threshold must be a finite value >= 0, got {self.risk_threshold}."
                )
            if self.risk_samples < 2:
                raise DaggerRunError(
                    f"risk_samples must be >= 2 (a std needs two samples), got {self.risk_samples}."
                )
            if self.risk_hold is not None and self.risk_hold < 2:
                raise DaggerRunError(
                    f"risk_hold must be >= 2 (episodes of one frame cannot be stored), got {self.risk_hold}."
                )
            if self.query_budget is not None and self.query_budget < 0:
                raise DaggerRunError(f"query_budget must be >= 0 or None, got {self.query_budget}.")
        if not self.hg_threshold > 0:
            raise DaggerRunError(f"hg_threshold must be > 0, got {self.hg_threshold}.")
        if self.student not in ("full", "proprio"):
            raise DaggerRunError(f"student must be full or proprio, got {self.student!r}.")
        if self.student == "proprio" and getattr(self.env, "obs_type", None) != "pixels_agent_pos":
            raise DaggerRunError(
                f"student=proprio hides the task state (object and goal), so the student needs a camera; got "
                f"env.obs_type={getattr(self.env, 'obs_type', None)!r}: add env.obs_type=pixels_agent_pos."
            )
        if not (self.state_noise >= 0 and np.isfinite(self.state_noise)):
            raise DaggerRunError(f"state_noise must be a finite std >= 0, got {self.state_noise}.")
        parse_schedule(self.beta, rounds=self.rounds).betas(self.rounds)  # raises ScheduleError early
