"""The suite's env-seed ranges: named, documented and disjoint, so replicates replicate and held-out means held out.

Every training seed ``s`` (``0 <= s < MAX_TRAINING_SEEDS``) owns its own block of env reset seeds,
``[s * BLOCK, (s + 1) * BLOCK)``, and inside each block the ranges below sit at fixed offsets:

==========================  ========================  ===========================================================
range                        offsets in a block         used for
==========================  ========================  ===========================================================
``demos``                    ``[0, 1000)``              expert demonstrations: DAgger's round 0, BC's demos, the
                                                        demo's and ``bench/learning.py``'s recordings
``comparison``               ``[1000, 100000)``         paired comparisons: ``lerobot compare`` (its default seed
                                                        1000), the demo's compare step, ``bench/learning.py``'s
                                                        evaluation (the same seeds for every policy: paired)
``dagger round i``           ``[100000 i, 100000 (i+1))`` DAgger's collection episodes of round ``i = 1 .. 9``
``evaluation``               ``[1000000, 1100000)``     a training seed's own evaluation: DAgger's per-round
                                                        learner-alone episodes (both arms of a study; the
                                                        perturbed evaluation reuses them on purpose: paired)
``reload``                   ``[1100000, 1200000)``     the demo's fresh-process evaluation of the pushed policy
==========================  ========================  ===========================================================

Training seed 0's block starts at 0, so its seeds are the ones the suite used before this module (demos ``0 + j``,
round ``i`` at ``100000 i + j``, evaluation ``1000000 + j``, compare ``1000 + j``); only the demo's reload moved
(from ``100000 + seed``, which DAgger's round 1 also collected on, to the ``reload`` range). Training seed ``s``
differs from seed 0 in every env seed, so a multi-seed study's runs share no demonstration, no collection episode
and no evaluation episode (before, consecutive training seeds shared all but one).

:func:`check_disjoint` refuses a set of named ranges that overlap, with a one-line error naming both; the DAgger
loop, the demo, ``studies/`` and ``bench/learning.py`` call it on the seeds they are about to use. Pure standard
library: ``studies/dagger_imitation.py`` loads this file by path inside imitation's own venv (no lerobot there).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Integral

#: Env seeds per training seed (every range of training seed s lies in [s * BLOCK, (s + 1) * BLOCK)).
BLOCK = 10_000_000
#: Training seeds with a block (s * BLOCK stays below 2**31, the largest seed every simulator takes).
MAX_TRAINING_SEEDS = 200
#: DAgger mixture rounds with a collection range (round 10 would reach the evaluation range).
MAX_ROUNDS = 9


class SeedRangeError(ValueError):
    """Seeds that would overlap, or fall outside their range; the message names both ranges and the fix."""


@dataclass(frozen=True)
class SeedRange:
    """A named range at ``offset`` within each training seed's block, ``size`` seeds long."""

    name: str
    offset: int
    size: int

    def first(self, training_seed: int) -> int:
        """The range's first env seed for ``training_seed``."""
        check_training_seed(training_seed)
        return int(training_seed) * BLOCK + self.offset

    def seeds(self, training_seed: int, n: int) -> range:
        """The first ``n`` env seeds of this range for ``training_seed`` (refuses ``n`` beyond the range)."""
        if n > self.size:
            raise SeedRangeError(
                f"{n} episodes do not fit the {self.name!r} seed range ({self.size} seeds per training seed, "
                "lerobot_embodied.seeds): use fewer episodes."
            )
        start = self.first(training_seed)
        return range(start, start + max(0, n))


DEMOS = SeedRange("demos", 0, 1000)
COMPARISON = SeedRange("comparison", 1000, 99_000)
EVALUATION = SeedRange("evaluation", 1_000_000, 100_000)
RELOAD = SeedRange("reload", 1_100_000, 100_000)


def collection(round_index: int) -> SeedRange:
    """DAgger's collection range of mixture round ``round_index`` (1 .. :data:`MAX_ROUNDS`)."""
    if not 1 <= round_index <= MAX_ROUNDS:
        raise SeedRangeError(
            f"DAgger round {round_index} has no collection seed range (rounds 1..{MAX_ROUNDS}; round {MAX_ROUNDS + 1} "
            "would collect on the evaluation seeds): use rounds <= 9."
        )
    return SeedRange(f"dagger round {round_index}", 100_000 * round_index, 100_000)


#: Every range of a block, in offset order.
LAYOUT: tuple[SeedRange, ...] = (
    DEMOS,
    COMPARISON,
    *(collection(i) for i in range(1, MAX_ROUNDS + 1)),
    EVALUATION,
    RELOAD,
)


def check_training_seed(training_seed: int) -> None:
    """Refuse a training seed without a block."""
    if not (isinstance(training_seed, Integral) and 0 <= training_seed < MAX_TRAINING_SEEDS):
        raise SeedRangeError(
            f"training seed {training_seed!r} has no env-seed block (0..{MAX_TRAINING_SEEDS - 1}, "
            "lerobot_embodied.seeds): use a seed in that range."
        )


def _fmt(r: range) -> str:
    return f"[{r.start}, {r.stop})"


def check_disjoint(named: Mapping[str, range]) -> None:
    """Refuse named seed ranges (``range`` objects, step 1) of which any two share a seed.

    Raises:
        SeedRangeError: one line naming both ranges, their bounds and how many seeds they share.
    """
    items = sorted(
        ((r.start, r.stop, name) for name, r in named.items() if len(r)), key=lambda t: (t[0], t[1])
    )
    reach: tuple[int, int, str] | None = None  # the range reaching furthest so far
    for start, stop, name in items:
        if reach is not None and start < reach[1]:
            shared = min(stop, reach[1]) - start
            raise SeedRangeError(
                f"seed ranges overlap: {reach[2]} {_fmt(range(reach[0], reach[1]))} and {name} "
                f"{_fmt(range(start, stop))} share {shared} seeds (from {start}); draw them from disjoint ranges "
                "(lerobot_embodied.seeds)."
            )
        if reach is None or stop > reach[1]:
            reach = (start, stop, name)


def dagger_ranges(training_seed: int, *, demos: int, rounds: int, per_round: int, eval_episodes: int,
                  eval_seed: int | None = None) -> dict[str, range]:  # fmt: skip
    """The seed ranges of one DAgger run (round 0's demos, each round's collection, the evaluation), by name.

    ``eval_seed`` replaces the evaluation range's first seed (``DaggerRunConfig.eval_seed``).
    """
    tag = f" (training seed {training_seed})"
    out = {DEMOS.name + tag: DEMOS.seeds(training_seed, demos)}
    for i in range(1, rounds + 1):
        rng = collection(i)
        out[rng.name + tag] = rng.seeds(training_seed, per_round)
    if eval_seed is None:
        out[EVALUATION.name + tag] = EVALUATION.seeds(training_seed, eval_episodes)
    else:
        out[f"evaluation (eval_seed={eval_seed})"] = range(eval_seed, eval_seed + eval_episodes)
    return out


def _check_layout() -> None:
    named = {r.name: range(r.offset, r.offset + r.size) for r in LAYOUT}
    check_disjoint(named)
    assert max(r.offset + r.size for r in LAYOUT) <= BLOCK, "a range leaves its training seed's block"
    assert MAX_TRAINING_SEEDS * BLOCK <= 2**31, "a block beyond the simulators' seed range"


_check_layout()
