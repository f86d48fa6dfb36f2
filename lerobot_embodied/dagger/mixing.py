"""Beta-mixing and expert queries: who acts at each step, and the checks on what the expert answers.

Shapes: ``N`` parallel envs, ``A`` action dim.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np


class ExpertError(RuntimeError):
    """The expert raised or answered something unusable (wrong shape, non-finite); the round stops here.

    Every episode completed before the error is already in the dataset; fix the expert and rerun with
    ``resume=true`` to continue from the last completed round.
    """


def mix_actions(
    expert: np.ndarray,
    learner: np.ndarray,
    beta: float,
    *,
    rng: np.random.Generator | Sequence[np.random.Generator],
) -> tuple[np.ndarray, np.ndarray]:
    """Execute the expert's action with probability ``beta`` (one independent coin per env), else the learner's.

    Args:
        expert: (N, A) expert actions (the labels).
        learner: (N, A) learner actions.
        beta: probability in [0, 1] that env n executes the expert's action this step.
        rng: the generator that draws the N coins (one ``rng.random(N)`` call per step), or N generators
            (env n draws its coin with one ``rng[n].random()`` call: per-episode streams, as the round loop uses).

    Returns:
        (executed (N, A) float32, from_expert (N,) bool).
    """
    expert = np.asarray(expert, dtype=np.float32)
    learner = np.asarray(learner, dtype=np.float32)
    if expert.shape != learner.shape or expert.ndim != 2:
        raise ValueError(
            f"expert and learner actions must both be (N, A); got {expert.shape} and {learner.shape}."
        )
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must be in [0, 1], got {beta}.")
    n = expert.shape[0]
    if isinstance(rng, np.random.Generator):
        coins = rng.random(n)  # (N,)
    else:
        if len(rng) != n:
            raise ValueError(
                f"got {len(rng)} generators for {n} envs; pass one per env or a single Generator."
            )
        coins = np.array([g.random() for g in rng])  # (N,)
    from_expert = coins < beta  # (N,)
    executed = np.where(from_expert[:, None], expert, learner).astype(np.float32)  # (N, A)
    return executed, from_expert


def check_expert_action(action: object, *, action_dim: int, where: str) -> np.ndarray:
    """Validate one expert answer: a finite (A,) array. Returns it as float32 (A,).

    Raises:
        ExpertError: naming ``where`` (env/episode/step), the shape or values received, and what was expected.
    """
    try:
        arr = np.asarray(action, dtype=np.float32)
    except (TypeError, ValueError) as e:
        raise ExpertError(
            f"expert returned {type(action).__name__} at {where}, which is not a numeric array: {e}. "
            f"expert_action() must return a finite array of shape ({action_dim},)."
        ) from e
    if arr.shape != (action_dim,):
        raise ExpertError(
            f"expert returned an action of shape {arr.shape} at {where}; expected ({action_dim},) "
            f"(the env's action space). Fix expert_action() and rerun with resume=true."
        )
    if not np.all(np.isfinite(arr)):
        raise ExpertError(
            f"expert returned a non-finite action {arr.tolist()} at {where}. "
            f"Fix expert_action() and rerun with resume=true."
        )
    return arr


def query_experts(
    experts: Sequence[Callable[[], object]], *, action_dim: int, where: Callable[[int], str]
) -> np.ndarray:
    """Ask every env's stateless expert for its action at the current state.

    Args:
        experts: N callables, ``experts[n]()`` is env n's ``expert_action()``.
        action_dim: A.
        where: ``where(n)`` describes env n's position (episode seed, step) for error messages.

    Returns:
        (N, A) float32 labels.

    Raises:
        ExpertError: when an expert raises, or answers a wrong shape or non-finite values.
    """
    out = np.empty((len(experts), action_dim), dtype=np.float32)
    for n, expert in enumerate(experts):
        try:
            answer = expert()
        except Exception as e:
            raise ExpertError(
                f"expert_action() raised {type(e).__name__}: {e} at {where(n)}. The round stopped; every "
                f"completed episode is in the dataset. Fix the expert and rerun with resume=true."
            ) from e
        out[n] = check_expert_action(answer, action_dim=action_dim, where=where(n))
    return out
