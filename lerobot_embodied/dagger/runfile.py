"""A DAgger run's folder: where everything goes, ``rounds.json`` and the identity a resume must match.

    out/dataset/                                  the aggregated LeRobotDataset (unless root= is given)
    out/checkpoints/round_<i>/pretrained_model/   one checkpoint per round (loadable like any policy)
    out/train/round_<i>/                          lerobot-train's output dir of that round
    out/rounds.json                               {"config": the run-defining arguments, "rounds": [RoundRecord]}
    out/learning_curve.png                        success (Wilson interval) against expert labels spent

``rounds.json`` records the run-defining arguments when the run starts (``config``, never rewritten); a resume
whose arguments differ (beta, episodes_per_round, seed, env.task, the learner, ...; see :func:`run_identity`) is
refused, naming the keys. ``rounds`` may grow: a resume can add rounds.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict, dataclass, is_dataclass
from pathlib import Path

import numpy as np

from lerobot_embodied.durable import atomic_write_json, check_output_folder, claim, swap_in

from .config import DaggerRunConfig, DaggerRunError
from .schedules import parse_schedule


@dataclass(frozen=True)
class RunPaths:
    """The files and folders of a run in ``out`` (see the module docstring)."""

    out: Path
    root: Path
    rounds: Path
    curve: Path
    ckpt: Path
    train: Path

    @classmethod
    def of(cls, cfg: DaggerRunConfig) -> RunPaths:
        out = Path(cfg.out)
        root = Path(cfg.root) if cfg.root else out / "dataset"
        return cls(
            out, root, out / "rounds.json", out / "learning_curve.png", out / "checkpoints", out / "train"
        )

    def checkpoint(self, round_index: int) -> Path:
        """The ``pretrained_model`` folder of round ``round_index``."""
        return self.ckpt / f"round_{round_index}" / "pretrained_model"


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


def read_rounds(out: str | Path) -> list[dict]:
    """The records of ``out/rounds.json`` (empty when absent)."""
    path = Path(out) / "rounds.json"
    return json.loads(path.read_text())["rounds"] if path.exists() else []


def write_rounds(paths: RunPaths, config: dict, records: list[dict]) -> None:
    """Write ``rounds.json`` atomically (strict JSON: a non-finite number is written as null)."""
    atomic_write_json(paths.rounds, {"config": config, "rounds": records})


def open_run(cfg: DaggerRunConfig, paths: RunPaths) -> tuple[dict, list[dict]]:
    """Start or (``resume=true``) continue the run in ``paths.out``; returns its recorded config and rounds.

    Raises:
        DaggerRunError: ``out`` already holds a run and ``resume`` is false; ``root`` exists and no run wrote it;
            a resume of a different run (:func:`check_resume`).
        CliError: a new run's ``out`` holds files no DAgger run wrote (the suite's output-folder rule).
    """
    records = read_rounds(paths.out)
    recorded = check_resume(cfg, paths.rounds) if cfg.resume else None
    started = paths.rounds.exists() or paths.ckpt.exists()
    if started and not cfg.resume:
        raise DaggerRunError(
            f"{str(paths.out)!r} already holds a DAgger run (rounds.json / checkpoints); pass resume=true "
            f"to continue it from its last completed round, or choose another out= (and root=)."
        )
    if not started and paths.root.exists() and not cfg.resume:
        raise DaggerRunError(
            f"root {str(paths.root)!r} already exists and no DAgger run in {str(paths.out)!r} wrote it (no "
            "rounds.json); DAgger builds its own aggregate dataset: choose a new root= (or leave it out), or move "
            "that folder away."
        )
    if not started:  # a new run: never into a folder of the user's (a DAgger run is known by its rounds.json)
        check_output_folder(paths.out, "dagger", hint="out=NEW_DIR")
        claim(paths.out, "dagger")
    paths.out.mkdir(parents=True, exist_ok=True)
    config = recorded if recorded is not None else config_summary(cfg)  # round 0's, kept verbatim
    if not paths.rounds.exists():
        write_rounds(paths, config, [])
    return config, records


def install_checkpoint(src: Path, dst: Path) -> None:
    """Copy ``src`` to ``dst`` (``.../round_<i>/pretrained_model``) so that ``dst`` appears complete or not at all."""
    dst.parent.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.parent.parent / f".{dst.parent.name}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    shutil.copytree(src, tmp / "pretrained_model")
    swap_in(tmp, dst.parent, old=dst.parent.parent / f".{dst.parent.name}.old")


#: Learner config fields that do not define the run (where it runs, where it would be pushed).
_NOT_RUN_DEFINING = frozenset(
    {"device", "push_to_hub", "pretrained_path", "repo_id", "private", "tags", "license", "use_amp",
     "input_features", "output_features"}
)  # fmt: skip


def learner_config(cfg: DaggerRunConfig) -> dict:
    """The learner's config fields as JSON values, without those in :data:`_NOT_RUN_DEFINING`."""
    fields = asdict(cfg.learner) if is_dataclass(cfg.learner) else {}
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
    new = {k: v for k, v in run_identity(config_summary(cfg)).items() if k in old}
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


def config_summary(cfg: DaggerRunConfig) -> dict:
    """The run-defining arguments of ``cfg`` as ``rounds.json`` records them (``config``, written once)."""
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
        "eval_seed": cfg.first_eval_seed,
        "batch_size": cfg.batch_size,
        "lr": cfg.lr,
        "learner": learner_config(cfg),
        "seed": cfg.seed,
    }
