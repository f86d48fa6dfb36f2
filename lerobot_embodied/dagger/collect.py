"""A round's rollouts: collecting its episodes (in this process or on a rollout backend) and evaluating a learner.

Both collection paths, :func:`collect_round` (``n_envs`` episodes through the learner at once, in this process) and
:func:`collect_round_on` (one episode per task on ``backend=serial|ray``, :mod:`.parallel`), write each finished
episode into the aggregate dataset and count it in one :class:`RoundTally`, which ``rounds.json`` reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .aggregate import EXPERT_LABELER
from .config import DaggerRunConfig, DaggerRunError
from .rollout import Gate, StudentView, load_learner, run_batch
from .teleop import HUMAN_LABELER, TeleopExpert


def _zero_timing() -> dict[str, float]:
    return {"expert_query": 0.0, "learner_inference": 0.0, "human": 0.0}


@dataclass
class RoundTally:
    """What a round's collection did: episodes, frames stored, expert labels / queries, takeovers, timing."""

    episodes: int = 0
    frames: int = 0  # frames aggregated (stored)
    expert_labels: int = 0
    expert_queries: int = 0  # expert answers spent, stored or not (H per label with labels=expert_plan)
    expert_executed: int = 0
    takeovers: int = 0
    successes: list[bool] = field(default_factory=list)  # of the collection rollouts (the mixture)
    timing: dict[str, float] = field(default_factory=_zero_timing)  # seconds within the collection

    def add(
        self, writer, *, segments, success, expert_labels, expert_queries, expert_executed, takeovers
    ) -> None:
        """Write one finished rollout's segments into the dataset (``writer``) and count it.

        One episode (DAgger) or the takeovers of one rollout (HG-DAgger) are durable together. Single-frame
        segments are not aggregated: LeRobot 0.6.1's per-episode stats are bool/int for a 1-frame episode but float
        for longer ones, and mixing both in one metadata write session fails its parquet schema check. Their
        expert queries still count as spent labels.
        """
        kept = [seg for seg in segments if len(seg) >= 2]
        if kept:
            writer.write_episodes(kept)
            self.frames += sum(len(seg) for seg in kept)
        self.episodes += 1
        self.expert_labels += expert_labels
        self.expert_queries += expert_queries
        self.expert_executed += expert_executed
        self.takeovers += takeovers
        self.successes.append(success)

    def add_timing(self, t: dict) -> None:
        """Add a rollout's ``{"expert_s", "learner_s"[, "human_s"]}`` seconds."""
        self.timing["expert_query"] += t["expert_s"]
        self.timing["learner_inference"] += t["learner_s"]
        self.timing["human"] += t.get("human_s", 0.0)


def round_gate(cfg: DaggerRunConfig, round_index: int, human: TeleopExpert | None = None) -> Gate:
    """The expert gate of a round (round 0 is always pure expert demonstrations: the person's, when human-gated)."""
    if cfg.variant == "human_gated":
        fps = float(cfg.env.fps) if cfg.realtime else None
        return Gate("human", teleop=human, always=round_index == 0, fps=fps)
    if round_index == 0:
        return Gate("beta")
    if cfg.variant == "dagger":
        chunk = int(getattr(cfg.learner, "n_action_steps", 1) or 1) if cfg.mixing == "per_chunk" else 1
        return Gate("beta", chunk=chunk)
    if cfg.variant == "hg_dagger":
        return Gate("hg", cfg.hg_threshold)
    hold = cfg.risk_hold if cfg.risk_hold is not None else max(2, int(cfg.learner.n_action_steps))
    return Gate("risk", cfg.risk_threshold, samples=cfg.risk_samples, hold=hold, budget=cfg.query_budget)


def student_view(cfg: DaggerRunConfig, rngs: list[np.random.Generator]) -> StudentView | None:
    """The learner's view of the env for ``cfg`` (None: the raw observation); ``rngs`` seed the state noise."""
    if cfg.student == "full" and cfg.state_noise == 0:
        return None
    return StudentView(drop_env_state=cfg.student == "proprio", state_noise=cfg.state_noise, rngs=rngs)


def make_envs(env_cfg, n: int, need_expert: bool = True, need_plan: bool = False) -> list:
    """``n`` gym envs of ``env_cfg``, checked for the expert DAgger queries (``expert_action``, ``expert_plan``)."""
    from lerobot_embodied.record import build_env

    envs = [build_env(env_cfg) for _ in range(n)]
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
) -> RoundTally:
    """Collect the episodes of one round not yet in the dataset, ``n_envs`` at a time; each is written as it ends."""
    from lerobot.utils.random_utils import set_seed

    todo = [s for s in cfg.episode_seeds(round_index) if s not in done_seeds]
    gate = round_gate(cfg, round_index, human)
    tally = RoundTally()
    for start in range(0, len(todo), cfg.n_envs):
        seeds = todo[start : start + cfg.n_envs]
        # The learner's sampling noise (torch's global RNG: rh_diffusion's initial noise) is the batch's own, as
        # on a backend (parallel.py: set_seed(s) per episode): without it a round's rollouts depended on what the
        # process drew before (round i-1's training and evaluation), so a resumed run collected other episodes.
        set_seed(seeds[0])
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
            plan_horizon=cfg.plan_horizon,
        )
        tally.add_timing(t)
        for res in results:
            tally.add(writer, segments=res.segments, success=res.success, expert_labels=res.expert_labels,
                      expert_queries=res.expert_queries, expert_executed=res.expert_executed,
                      takeovers=res.takeovers)  # fmt: skip
            res.segments = []
    return tally


def collect_round_on(pool, cfg: DaggerRunConfig, round_index: int, beta: float, *, writer, done_seeds: set[int],
                     learner_path: str | None) -> RoundTally:  # fmt: skip
    """:func:`collect_round` on a rollout backend (``pool``: a ``SerialRollouts`` or ``RayRollouts`` on ``cfg.env``).

    Each episode is one task (:func:`.parallel.collection_tasks`); the workers load the learner from
    ``learner_path`` (the previous round's checkpoint; None in round 0: pure expert demonstrations). Finished
    episodes are written in seed order (one that finishes early waits for those before it), so the dataset does
    not depend on the backend or the workers' timing.
    """
    from .parallel import collection_tasks

    seeds = [s for s in cfg.episode_seeds(round_index) if s not in done_seeds]
    tasks = collection_tasks(cfg, round_index, beta, seeds, learner_path=learner_path,
                             gate=round_gate(cfg, round_index), features=writer.features)  # fmt: skip
    tally = RoundTally()
    finished: dict[int, dict] = {}
    next_i = 0  # seeds[:next_i] are written
    for task, rec in pool.map(tasks):
        finished[task.seed] = rec
        while next_i < len(seeds) and seeds[next_i] in finished:  # write in seed order
            res = finished.pop(seeds[next_i])
            next_i += 1
            tally.add(writer, segments=res["segments"], success=res["success"],
                      expert_labels=res["expert_labels"], expert_queries=res["expert_queries"],
                      expert_executed=res["expert_executed"], takeovers=res["takeovers"])  # fmt: skip
            tally.add_timing(res["timing"])
    return tally


def evaluate(cfg: DaggerRunConfig, ckpt: Path, envs: list) -> list[bool]:
    """Success of the learner at ``ckpt`` alone (beta = 0) on seeds ``first_eval_seed + j``, j < eval_episodes."""
    from lerobot.utils.random_utils import set_seed

    bundle = load_learner(str(ckpt), cfg.env, device=cfg.device)
    first = cfg.first_eval_seed
    successes: list[bool] = []
    for start in range(0, cfg.eval_episodes, cfg.n_envs):
        seeds = [first + j for j in range(start, min(cfg.eval_episodes, start + cfg.n_envs))]
        set_seed(seeds[0])  # each batch's sampling noise is its own (not the earlier batches' leftovers)
        rngs = [np.random.default_rng([cfg.seed, 7, s]) for s in seeds]
        view = student_view(cfg, [np.random.default_rng([cfg.seed, 7, s, 1]) for s in seeds])
        results, _ = run_batch(envs, seeds, env_cfg=cfg.env, learner=bundle, beta=0.0, rngs=rngs, view=view)
        successes.extend(r.success for r in results)
    return successes


def eval_floor(cfg: DaggerRunConfig) -> list[bool] | None:
    """Do-nothing success on the evaluation seeds, or None for an env type without a floor (not the suite's)."""
    from lerobot_env_embodied import do_nothing_floor

    from lerobot_embodied.floors import SUITE_ENV_TYPES

    if cfg.env.type not in SUITE_ENV_TYPES:
        return None
    first = cfg.first_eval_seed
    return do_nothing_floor(cfg.env, [first + j for j in range(cfg.eval_episodes)])


def stored_counts(root: Path, round_index: int) -> dict:
    """Frames / executed-by-expert / episodes of a round as stored (used for episodes written before a resume)."""
    from .aggregate import read_provenance

    prov = read_provenance(root)
    m = prov["round"] == round_index
    return {
        "frames": int(m.sum()),
        "expert_executed": int((prov["intervention"][m]).sum()) if m.any() else 0,
        "episodes": len(np.unique(prov["episode_index"][m])) if m.any() else 0,
        "total_labels": int(prov["round"].size),
    }
