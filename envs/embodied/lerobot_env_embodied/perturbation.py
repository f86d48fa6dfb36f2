"""Test-time perturbations of a Fetch episode: noise on the executed actions and a sideways shove of the block.

They measure what imitation learning's compounding error does to a policy (where DAgger should beat behaviour
cloning): off by default; e.g. ``lerobot eval ... env.perturb.action_noise=0.3 env.perturb.shove=0.05``.

- ``action_noise``: std of Gaussian noise added to every executed action (action units, before the env clips to
  [-1, 1]); drawn from a generator seeded by the episode's reset seed (stream 2), so the same seed gives the same
  noise whatever the policy does.
- ``shove``: at step ``shove_step`` the block is moved this many metres sideways, perpendicular to the
  block-to-goal line in the table plane (the side is a fair coin of the same per-episode generator), at rest.
  Tasks with a block only (FetchPush-v4, FetchPickAndPlace-v4).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lerobot_env_embodied.randomization import options_mapping

PERTURBATION_KEYS: tuple[str, ...] = ("action_noise", "shove", "shove_step")


@dataclass
class PerturbationConfig:
    """``--env.perturb.*``: test-time perturbations (all off by default)."""

    # Std of Gaussian noise on every executed action (action units, before clipping); 0 = none.
    action_noise: float = 0.0
    # Sideways displacement of the block (metres, perpendicular to block -> goal) at `shove_step`; 0 = none.
    shove: float = 0.0
    # The env step (0-based, counted from reset) before which the block is shoved.
    shove_step: int = 20


def normalize_perturbation(perturb: Any) -> PerturbationConfig:
    """A checked :class:`PerturbationConfig` from a config, a mapping or None (off).

    Raises:
        ValueError: an unknown key, a negative or non-finite magnitude, or a negative step (the message names the
            value and the fix).
    """
    if perturb is None:
        return PerturbationConfig()
    perturb = options_mapping(perturb, "perturb", "PerturbationConfig", "perturbation", PERTURBATION_KEYS)
    cfg = PerturbationConfig(**perturb)
    for name in ("action_noise", "shove"):
        value = getattr(cfg, name)
        if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
            raise ValueError(
                f"`perturb.{name}` must be a finite number >= 0 (0 = off), e.g. --env.perturb.{name}=0.3. "
                f"Got {value!r}."
            )
    if not (isinstance(cfg.shove_step, int) and cfg.shove_step >= 0):
        raise ValueError(
            f"`perturb.shove_step` must be an integer step >= 0, e.g. --env.perturb.shove_step=20. "
            f"Got {cfg.shove_step!r}."
        )
    return cfg


def shove_offset(obj_xy: np.ndarray, goal_xy: np.ndarray, shove: float, side: float) -> np.ndarray:
    """(2,) the block's displacement: ``shove`` metres along the unit normal of block -> goal, on ``side`` (+-1).

    When the block sits on the goal (no line), the normal of the x axis is used.
    """
    d = np.asarray(goal_xy, dtype=np.float64) - np.asarray(obj_xy, dtype=np.float64)  # (2,)
    norm = float(np.linalg.norm(d))
    u = d / norm if norm > 1e-9 else np.array([1.0, 0.0])
    normal = np.array([-u[1], u[0]])  # u rotated by +90 degrees
    return float(side) * float(shove) * normal
