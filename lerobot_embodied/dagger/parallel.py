"""DAgger collection on a rollout backend: ``lerobot dagger ... backend=serial|ray workers=N``.

Each collection episode is an independent :class:`~lerobot_embodied.rollouts.episodes.EpisodeTask`: a worker runs
it with :func:`~lerobot_embodied.dagger.rollout.run_batch` on one env (``n_envs=1``), the round's learner (loaded
once per worker from the previous round's checkpoint, shipped by the backend) and the env's expert, with the same
per-episode generators as the serial loop (coins ``[seed, round, s]``, student noise ``[seed, round, s, 1]``) and
``set_seed(s)`` first, so the learner's sampling is the episode's own too. Workers return the episode's frames;
the driver writes them into the aggregated LeRobotDataset with their provenance, in seed order (an episode that
finishes early waits for those before it), so the dataset does not depend on the backend or on the workers'
timing, and a crash leaves a prefix of the round that ``resume=true`` completes.

The driver side is :func:`lerobot_embodied.dagger.collect.collect_round_on`. Without ``backend=`` the round loop
batches ``n_envs`` episodes through the learner at once (:func:`~lerobot_embodied.dagger.collect.collect_round`);
its learner samples one generator across the batch, so its episodes are not per-episode reproducible.
"""

from __future__ import annotations

import numpy as np

from .aggregate import EXPERT_LABELER
from .rollout import Gate, StudentView, run_batch

#: The runner of a DAgger collection episode (see :class:`~lerobot_embodied.rollouts.episodes.EpisodeTask`).
DAGGER_RUNNER = "lerobot_embodied.dagger.parallel:dagger_task"


class BackendRefusedError(ValueError):
    """A DAgger setting whose episodes are not independent, so they cannot run on a rollout backend."""


def check_backend(cfg) -> None:
    """Refuse what cannot run as independent episodes: a person at the driver, a label budget shared by a round."""
    if cfg.variant == "human_gated":
        raise BackendRefusedError(
            "variant=human_gated runs where the person is: drop backend= (collection stays in this process)."
        )
    if cfg.variant == "risk_gated" and cfg.query_budget is not None:
        raise BackendRefusedError(
            f"query_budget={cfg.query_budget} is spent by a round's episodes in order, so they are not independent: "
            "drop backend= or query_budget=."
        )
    if cfg.labels == "expert_plan":
        raise BackendRefusedError(
            "labels=expert_plan plans on a copy of the simulator inside the in-process collection loop; the "
            "backend's episodes do not plan: drop backend=, or use labels=window."
        )


def dagger_task(worker, task) -> dict:
    """Run one DAgger collection episode on ``worker`` (a ``RolloutWorker``); returns its result as plain values.

    ``task.options``: ``round``, ``beta``, ``labeler``, ``run_seed`` (the run's ``seed``), ``gate`` (the
    :class:`Gate` fields), ``view`` (the :class:`StudentView` fields or None) and ``features`` (the dataset's).

    Returns:
        ``{"seed", "success", "length", "expert_labels", "expert_queries", "expert_executed", "takeovers",
        "segments", "timing"}``;
        ``segments``: the recorded frames as lists of dataset rows (as :class:`~.rollout.EpisodeResult` holds them).
    """
    from lerobot.utils.random_utils import set_seed

    opts = task.options
    r, s, run_seed = int(opts["round"]), int(task.seed), int(opts["run_seed"])
    learner = worker.policy(task.policy) if task.policy is not None else None
    view = None
    if opts["view"] is not None:
        view = StudentView(**opts["view"], rngs=[np.random.default_rng([run_seed, r, s, 1])])
    set_seed(s)
    [res], timing = run_batch(
        worker.gym_envs(1),
        [s],
        env_cfg=worker.env_cfg,
        learner=learner,
        beta=float(opts["beta"]),
        rngs=[np.random.default_rng([run_seed, r, s])],
        gate=Gate(**opts["gate"]),
        record={"round": r, "beta": float(opts["beta"]), "labeler": opts["labeler"]},
        features=opts["features"],
        view=view,
    )
    return {
        "seed": res.seed,
        "success": res.success,
        "length": res.length,
        "expert_labels": res.expert_labels,
        "expert_queries": res.expert_queries,
        "expert_executed": res.expert_executed,
        "takeovers": res.takeovers,
        "segments": res.segments,
        "timing": timing,
    }


def collection_tasks(
    cfg, round_index: int, beta: float, seeds: list[int], *, learner_path, gate: Gate, features
):
    """The round's episodes as tasks (one per seed, keyed by it), for :func:`.collect.collect_round_on`."""
    from lerobot_embodied.rollouts.episodes import EpisodeTask

    view = None
    if cfg.student != "full" or cfg.state_noise != 0:
        view = {"drop_env_state": cfg.student == "proprio", "state_noise": cfg.state_noise}
    gate_fields = {"kind": gate.kind, "threshold": gate.threshold, "samples": gate.samples, "hold": gate.hold,
                   "chunk": gate.chunk}  # fmt: skip
    options = {"round": round_index, "beta": beta, "labeler": EXPERT_LABELER, "run_seed": cfg.seed,
               "gate": gate_fields, "view": view, "features": features}  # fmt: skip
    return [EpisodeTask(key=str(s), seed=s, policy=learner_path, runner=DAGGER_RUNNER, options=options)
            for s in seeds]  # fmt: skip
