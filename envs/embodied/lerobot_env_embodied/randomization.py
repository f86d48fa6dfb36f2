"""Per-episode domain randomization of a MuJoCo model.

The randomizer keeps nominal copies of the arrays it touches, restores them before every episode and then, when
a range is configured, samples one value per quantity from a seeded generator:

- ``friction``: the *absolute* sliding friction coefficient (``geom_friction[:, 0]``) written onto every geom of
  the task's touching surfaces (MuJoCo uses the larger friction of two touching geoms, so both sides are set).
- ``mass_scale``: a factor on ``body_mass`` and ``body_inertia`` of the task's bodies.
- ``damping_scale``: a factor on ``dof_damping`` of the task's degrees of freedom.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, is_dataclass
from typing import Any

import mujoco
import numpy as np

RANDOMIZATION_KEYS: tuple[str, ...] = ("friction", "mass_scale", "damping_scale")


def options_mapping(value: Any, field: str, config: str, what: str, keys: tuple[str, ...]) -> Mapping:
    """``value`` (a config dataclass or a mapping) as a mapping whose keys are all in ``keys``.

    Raises:
        ValueError: not a config or mapping, or an unknown key (named, with the valid ones).
    """
    if is_dataclass(value):
        value = asdict(value)
    if not isinstance(value, Mapping):
        raise ValueError(f"`{field}` must be a {config} or a dict with keys {keys}. Got {value!r}.")
    unknown = set(value) - set(keys)
    if unknown:
        raise ValueError(f"Unknown {what} key(s) {sorted(unknown)}. Valid keys: {list(keys)}.")
    return value


def normalize_randomization(randomize: Any) -> dict[str, tuple[float, float] | None]:
    """Turn a ``RandomizationConfig``, a mapping or None into ``{key: (low, high) | None}``.

    Raises:
        ValueError: for an unknown key or a malformed range (the message names the value and the fix).
    """
    if randomize is None:
        return dict.fromkeys(RANDOMIZATION_KEYS)
    randomize = options_mapping(
        randomize, "randomize", "RandomizationConfig", "randomization", RANDOMIZATION_KEYS
    )
    out: dict[str, tuple[float, float] | None] = {}
    for key in RANDOMIZATION_KEYS:
        out[key] = validate_range(key, randomize.get(key))
    return out


def validate_range(name: str, value: Sequence[float] | None) -> tuple[float, float] | None:
    """Check a ``[low, high]`` range: two finite numbers with ``0 < low <= high``; None means off."""
    if value is None:
        return None
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(
            f"`randomize.{name}` must be a list of two numbers [low, high], e.g. "
            f"--env.randomize.{name}=[0.5,1.5]. Got {value!r}."
        ) from None
    if not (np.isfinite(low) and np.isfinite(high) and 0.0 < low <= high):
        raise ValueError(
            f"`randomize.{name}` must satisfy 0 < low <= high, e.g. [0.5,1.5]. Got {list(value)!r}; "
            "swap the bounds or pick positive values."
        )
    return (low, high)


class DomainRandomizer:
    """Samples and applies per-episode physics parameters on a MuJoCo model.

    Args:
        model: the ``mujoco.MjModel`` to edit in place.
        ranges: ``{key: (low, high) | None}`` as returned by :func:`normalize_randomization`.
        friction_geoms: ids of the geoms whose sliding friction is set (both touching surfaces).
        mass_bodies: ids of the bodies whose mass and inertia are scaled.
        damping_dofs: ids of the dofs whose damping is scaled.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        ranges: Mapping[str, tuple[float, float] | None],
        *,
        friction_geoms: Sequence[int],
        mass_bodies: Sequence[int],
        damping_dofs: Sequence[int],
    ):
        self.model = model
        self.ranges = dict(ranges)
        self.friction_geoms = np.asarray(friction_geoms, dtype=np.int64)
        self.mass_bodies = np.asarray(mass_bodies, dtype=np.int64)
        self.damping_dofs = np.asarray(damping_dofs, dtype=np.int64)
        self.nominal_friction = model.geom_friction.copy()
        self.nominal_mass = model.body_mass.copy()
        self.nominal_inertia = model.body_inertia.copy()
        self.nominal_damping = model.dof_damping.copy()

    @property
    def enabled(self) -> bool:
        """True when at least one range is configured."""
        return any(r is not None for r in self.ranges.values())

    def restore(self) -> None:
        """Write the nominal arrays back into the model."""
        self.model.geom_friction[:] = self.nominal_friction
        self.model.body_mass[:] = self.nominal_mass
        self.model.body_inertia[:] = self.nominal_inertia
        self.model.dof_damping[:] = self.nominal_damping

    def sample_and_apply(self, rng: np.random.Generator) -> dict[str, float]:
        """Restore the nominal model, then sample every configured quantity from ``rng`` and apply it.

        Returns:
            ``{key: value}`` (Python floats) for the configured keys only; empty when randomization is off.
        """
        self.restore()
        sampled: dict[str, float] = {}
        for key in RANDOMIZATION_KEYS:  # fixed order: reproducible draws
            rng_range = self.ranges.get(key)
            if rng_range is None:
                continue
            sampled[key] = float(rng.uniform(rng_range[0], rng_range[1]))
        if "friction" in sampled:
            self.model.geom_friction[self.friction_geoms, 0] = sampled["friction"]
        if "mass_scale" in sampled:
            s = sampled["mass_scale"]
            self.model.body_mass[self.mass_bodies] = self.nominal_mass[self.mass_bodies] * s
            self.model.body_inertia[self.mass_bodies] = self.nominal_inertia[self.mass_bodies] * s
        if "damping_scale" in sampled:
            s = sampled["damping_scale"]
            self.model.dof_damping[self.damping_dofs] = self.nominal_damping[self.damping_dofs] * s
        return sampled


def episode_rng(seed: int | None, stream: int, fallback: np.random.Generator) -> np.random.Generator:
    """A generator for one purpose (``stream``) of one episode.

    With a seed, it depends only on ``(seed, stream)``, so enabling randomization does not change the initial state
    or the expert's mode for a given seed. Without a seed (autoreset), it is drawn from ``fallback`` (the env's own
    seeded generator), so a whole seeded run stays reproducible.
    """
    if seed is not None:
        return np.random.default_rng(np.random.SeedSequence([int(seed), stream]))
    return np.random.default_rng(fallback.integers(0, 2**63 - 1))
