"""Beta schedules: the probability that the EXPERT's action is executed in DAgger round ``i``.

Round 0 is always pure expert demonstrations (beta = 1); a schedule gives beta for the mixture rounds
``i = 1 .. rounds``. Specs (the ``beta=`` option of ``lerobot dagger``):

| spec            | beta_i                                        | imitation's equivalent          |
|-----------------|-----------------------------------------------|---------------------------------|
| ``constant:C``  | ``C`` (a bare number ``C`` means the same)    | —                               |
| ``linear``      | ``max(0, 1 - i / rounds)``                    | ``LinearBetaSchedule(rounds)``  |
| ``linear:R``    | ``max(0, 1 - i / R)``                         | ``LinearBetaSchedule(R)``       |
| ``exp:D``       | ``D ** i``                                    | ``ExponentialBetaSchedule(D)``  |
| ``0.9,0.5,0``   | the i-th value (one per round, ``[..]`` ok)   | —                               |
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class ScheduleError(ValueError):
    """A beta schedule spec that cannot be used; the message says what to write instead."""


_HELP = "Use constant:C, linear, linear:R, exp:D or a list such as 0.9,0.5,0.2 (one value per round)."


@dataclass(frozen=True)
class BetaSchedule:
    """A parsed beta schedule; call it with a round index ``i >= 0`` (round 0 -> 1.0).

    Attributes:
        kind: ``constant``, ``linear``, ``exp`` or ``list``.
        value: C for constant, R (rampdown rounds, None = ``rounds``) for linear, D for exp.
        values: the per-round list for ``list`` (round 1 is ``values[0]``).
        rounds: the number of mixture rounds it is used for (linear's default R; list length check).
    """

    kind: str
    value: float | None = None
    values: tuple[float, ...] = ()
    rounds: int | None = None

    def __call__(self, round_index: int) -> float:
        """Beta for round ``round_index`` (0 = expert demonstrations, always 1.0)."""
        if round_index < 0:
            raise ScheduleError(f"round index must be >= 0, got {round_index}.")
        if round_index == 0:
            return 1.0
        if self.kind == "constant":
            return float(self.value)
        if self.kind == "exp":
            return float(self.value) ** round_index
        if self.kind == "linear":
            ramp = self.value if self.value is not None else self.rounds
            if ramp is None:
                raise ScheduleError("`linear` needs the number of rounds: use linear:R or pass rounds=.")
            return max(0.0, 1.0 - round_index / float(ramp))
        if round_index > len(self.values):
            raise ScheduleError(
                f"beta list {list(self.values)} has {len(self.values)} values but round {round_index} was asked; "
                f"give one value per round (rounds={self.rounds})."
            )
        return float(self.values[round_index - 1])

    def betas(self, rounds: int) -> list[float]:
        """``[beta_0 = 1, beta_1, ..., beta_rounds]``."""
        return [self(i) for i in range(rounds + 1)]


def _prob(text: str, spec: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ScheduleError(f"beta schedule {spec!r}: {text!r} is not a number. {_HELP}") from None
    if not (math.isfinite(v) and 0.0 <= v <= 1.0):
        raise ScheduleError(f"beta schedule {spec!r}: every beta must be in [0, 1], got {v}. {_HELP}")
    return v


def parse_schedule(spec: str | float | list | tuple, *, rounds: int | None = None) -> BetaSchedule:
    """Parse a schedule spec (see the module table) into a :class:`BetaSchedule`.

    Args:
        spec: ``"exp:0.7"``, ``"linear"``, ``"linear:4"``, ``"constant:0.5"``, ``"0.5"``, ``"0.9,0.5,0"``,
            a float, or a list of floats (one per mixture round).
        rounds: the number of mixture rounds (needed by bare ``linear``; lists must have exactly this many values).

    Raises:
        ScheduleError: an unknown kind, a value outside [0, 1] (D must be in (0, 1]), R < 1, a list of the wrong length.
    """
    if rounds is not None and rounds < 0:
        raise ScheduleError(f"rounds must be >= 0, got {rounds}.")
    if isinstance(spec, int | float) and not isinstance(spec, bool):
        return BetaSchedule("constant", value=_prob(str(spec), str(spec)), rounds=rounds)
    if isinstance(spec, list | tuple):
        values = tuple(_prob(str(v), str(spec)) for v in spec)
        return _list_schedule(values, spec, rounds)
    if not isinstance(spec, str) or not spec.strip():
        raise ScheduleError(f"beta schedule must be a non-empty string, got {spec!r}. {_HELP}")
    text = spec.strip().lower()
    kind, _, arg = text.partition(":")
    if kind == "constant":
        if not arg:
            raise ScheduleError(f"beta schedule {spec!r}: constant needs a value, e.g. constant:0.5.")
        return BetaSchedule("constant", value=_prob(arg, spec), rounds=rounds)
    if kind in ("exp", "exponential"):
        if not arg:
            raise ScheduleError(f"beta schedule {spec!r}: exp needs a decay, e.g. exp:0.7.")
        d = _prob(arg, spec)
        if d == 0.0:
            raise ScheduleError(
                f"beta schedule {spec!r}: the decay D must be in (0, 1]; use constant:0 instead."
            )
        return BetaSchedule("exp", value=d, rounds=rounds)
    if kind == "linear":
        if not arg:
            return BetaSchedule("linear", value=None, rounds=rounds)
        try:
            ramp = float(arg)
        except ValueError:
            raise ScheduleError(
                f"beta schedule {spec!r}: R in linear:R must be a number of rounds."
            ) from None
        if not ramp >= 1:
            raise ScheduleError(f"beta schedule {spec!r}: R in linear:R must be >= 1, got {ramp}.")
        return BetaSchedule("linear", value=ramp, rounds=rounds)
    body = text.strip("[]() ")
    parts = [p for p in body.replace(" ", ",").split(",") if p]
    if not parts:
        raise ScheduleError(f"beta schedule {spec!r} is empty. {_HELP}")
    if len(parts) == 1 and ":" not in body:
        return BetaSchedule("constant", value=_prob(parts[0], spec), rounds=rounds)
    return _list_schedule(tuple(_prob(p, spec) for p in parts), spec, rounds)


def _list_schedule(values: tuple[float, ...], spec, rounds: int | None) -> BetaSchedule:
    if not values:
        raise ScheduleError(f"beta schedule {spec!r} is empty. {_HELP}")
    if rounds is not None and len(values) != rounds:
        raise ScheduleError(
            f"beta list {list(values)} has {len(values)} values for rounds={rounds}; give exactly one per round."
        )
    return BetaSchedule("list", values=values, rounds=rounds)
