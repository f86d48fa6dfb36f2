"""The DAgger round loop around any LeRobot policy, with a stateless simulated expert.

    from lerobot_embodied.dagger.config import DaggerRunConfig
    from lerobot_embodied.dagger.loop import run_dagger
    records = run_dagger(DaggerRunConfig(env=FetchEnv(task="FetchPush-v4"), policy=DaggerConfig(learner=...), ...))

Round 0: ``demo_episodes`` expert demonstrations (beta = 1), then behaviour cloning. Round i >= 1: roll out the
mixture (expert action with probability beta_i, else the round i-1 learner's) and label EVERY visited state with
the expert; append to the same LeRobotDataset with provenance; retrain through LeRobot's own training loop
(:mod:`.train`, warm-started from round i-1 or from scratch); evaluate the learner alone on fixed seeds. With
``labels=expert_plan`` each labelled state also stores the expert's own H-step plan from a restored copy of the
simulator (``env.expert_plan(H)``), the learner trains on it instead of LeRobot's action window (the in-memory data
path), and the state costs H expert queries in the budget.

Where each part lives: the options and their checks in :mod:`.config`, the run folder (``rounds.json``, the
checkpoints, the identity a resume must match) in :mod:`.runfile`, the round's rollouts and their tally in
:mod:`.collect` (:mod:`.parallel` on a rollout backend), the round's training in :mod:`.train`.

``resume=true`` continues a killed run: finished rounds are skipped, a round whose episodes are partly in the
dataset collects only the missing ones (same seeds), an unfinished training restarts.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict

import numpy as np

from .aggregate import AggregateWriter, dagger_features, episodes_per_round
from .collect import (
    RoundTally,
    collect_round,
    collect_round_on,
    eval_floor,
    evaluate,
    make_envs,
    stored_counts,
)
from .config import DaggerRunConfig, DaggerRunError
from .rollout import load_learner
from .runfile import RoundRecord, RunPaths, install_checkpoint, open_run, write_rounds
from .schedules import parse_schedule
from .teleop import TeleopExpert
from .train import train_round

log = logging.getLogger("lerobot_embodied.dagger")


def _human_expert(cfg: DaggerRunConfig, teleop) -> tuple[TeleopExpert | None, bool]:
    """The person as the expert (``variant=human_gated``) and whether this run built (and so closes) the device."""
    if cfg.variant != "human_gated":
        return None, False
    owns = teleop is None
    if owns:
        if cfg.teleop is None:
            raise DaggerRunError(
                "variant=human_gated needs a teleoperator: teleop.type=keyboard_ee (or gamepad, a leader arm...)."
            )
        from lerobot.teleoperators.utils import make_teleoperator_from_config

        teleop = make_teleoperator_from_config(cfg.teleop)
    return TeleopExpert(
        teleop, keys=cfg.teleop_keys, scale=cfg.teleop_scale or 1.0, offset=cfg.teleop_offset
    ), owns


def _round_record(cfg: DaggerRunConfig, r: int, beta: float, *, tally: RoundTally, before: dict | None,
                  stored: dict, spent_before: int, successes: list[bool], floor: list[bool], ckpt,
                  seconds: dict) -> RoundRecord:  # fmt: skip
    """The ``rounds.json`` line of round ``r`` (``before``: what a resume found stored of it already)."""
    from lerobot_embodied_eval.intervals import proportion_ci

    ci = proportion_ci(sum(successes), len(successes), method="wilson", level=cfg.level)
    per_label = cfg.plan_horizon or 1  # expert queries one label costs (H with labels=expert_plan)
    # queried, stored or not (episodes stored before a resume: their frames, times per_label)
    spent = (before["frames"] * per_label if before else 0) + tally.expert_queries
    return RoundRecord(
        round=r,
        beta=beta,
        variant=cfg.variant if r > 0 else "expert_demos",
        episodes=(before["episodes"] if before else 0) + tally.episodes,
        frames=stored["frames"],
        expert_labels=stored["frames"],  # every stored frame carries an expert label
        expert_labels_total=stored["total_labels"],
        expert_labels_spent=spent,
        expert_labels_spent_total=spent_before + spent,
        queries_per_label=per_label,
        expert_executed=stored["expert_executed"],
        takeovers=tally.takeovers,
        rollout_success_rate=float(np.mean(tally.successes)) if tally.successes else None,
        success_rate=ci.estimate,
        ci_low=ci.low,
        ci_high=ci.high,
        ci_method=f"wilson {cfg.level:g}",
        eval_episodes=len(successes),
        eval_successes=[bool(s) for s in successes],
        checkpoint=str(ckpt),
        seconds={k: round(v, 3) for k, v in {**seconds, **tally.timing}.items()},
        floor=sum(floor) if floor else None,
        beyond_floor=sum(1 for ok, z in zip(successes, floor) if ok and not z) if floor else None,
    )


def run_dagger(cfg: DaggerRunConfig, *, on_round=None, teleop=None, backend=None) -> list[dict]:
    """Run (or, with ``cfg.resume``, continue) DAgger; returns the ``rounds.json`` records.

    Args:
        cfg: the run's options (:class:`~.config.DaggerRunConfig`, checked when it was built).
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
    from .plots import plot_learning_curve

    on_backend = (
        backend is not None and backend.kind is not None
    )  # rollout backends (lerobot_embodied.rollouts)
    if on_backend:
        from .parallel import check_backend

        check_backend(cfg)
    paths = RunPaths.of(cfg)
    run_config, records = open_run(cfg, paths)
    schedule = parse_schedule(cfg.beta, rounds=cfg.rounds)
    writer = AggregateWriter(root=paths.root, repo_id=cfg.repo_id, fps=cfg.env.fps, video=cfg.video,
                             features=dagger_features(cfg.env, student=cfg.student, plan_horizon=cfg.plan_horizon))  # fmt: skip
    human, owns_teleop = _human_expert(cfg, teleop)
    envs = make_envs(cfg.env, cfg.n_envs, need_expert=human is None, need_plan=cfg.labels == "expert_plan")
    pool = None  # a rollout backend for the collection episodes (backend=serial|ray)
    try:
        if on_backend:
            from lerobot_embodied.rollouts.backends import open_backend

            pool = open_backend(backend, cfg.env, device=cfg.device)
        floor: list[bool] | None = (
            None  # the evaluation seeds' do-nothing floor, computed once when first needed
        )
        for r in range(len(records), cfg.rounds + 1):
            beta = schedule(r)
            t_round = time.perf_counter()
            done = episodes_per_round(paths.root).get(r, [])
            prev_ckpt = paths.checkpoint(r - 1) if r > 0 else None
            if done:
                log.info("round %d: %d episodes already in the dataset, collecting the rest", r, len(done))
            before = stored_counts(paths.root, r) if done else None
            if pool is not None:  # the workers load the learner (shipped from prev_ckpt) themselves
                tally = collect_round_on(pool, cfg, r, beta, writer=writer, done_seeds=set(done),
                                         learner_path=str(prev_ckpt) if r > 0 else None)  # fmt: skip
            else:
                learner = None if r == 0 else load_learner(str(prev_ckpt), cfg.env, device=cfg.device)
                tally = collect_round(cfg, r, beta, envs=envs, writer=writer, done_seeds=set(done),
                                      learner=learner, human=human)  # fmt: skip
            t_collect = time.perf_counter() - t_round
            ckpt = paths.checkpoint(r)
            t0 = time.perf_counter()
            if not ckpt.exists():
                last = train_round(cfg, root=paths.root, train_dir=paths.train / f"round_{r}", prev_ckpt=prev_ckpt,
                                   round_index=r)  # fmt: skip
                install_checkpoint(last, ckpt)
            t_train = time.perf_counter() - t0
            t0 = time.perf_counter()
            successes = evaluate(cfg, ckpt, envs)
            t_eval = time.perf_counter() - t0
            if floor is None:
                floor = eval_floor(cfg) or []
            spent_before = int(records[-1]["expert_labels_spent_total"]) if records else 0
            rec = _round_record(cfg, r, beta, tally=tally, before=before, stored=stored_counts(paths.root, r),
                                spent_before=spent_before, successes=successes, floor=floor, ckpt=ckpt,
                                seconds={"collect": t_collect, "train": t_train, "eval": t_eval})  # fmt: skip
            records.append(asdict(rec))
            write_rounds(paths, run_config, records)
            plot_learning_curve(records, paths.curve, title=f"DAgger on {cfg.env.type}/{cfg.env.task}",
                                floor=sum(floor) / len(floor) if floor else None)  # fmt: skip
            log.info(
                "round %d: beta=%.3f labels=%d success=%.3f [%.3f, %.3f]%s",
                r, beta, rec.expert_labels_total, rec.success_rate, rec.ci_low, rec.ci_high,
                f"; do-nothing floor {rec.floor}/{len(floor)}, beyond it {rec.beyond_floor}/{len(floor) - rec.floor}"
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
