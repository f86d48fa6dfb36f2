"""Input checks shared by the statistics modules; every failure is a ``ValueError`` that quotes the value."""

from __future__ import annotations

import math
import numbers

import numpy as np


def count(name: str, value: object, *, allow_zero: bool = True) -> int:
    """Return ``value`` as a Python int if it is a non-negative whole number, else raise ``ValueError``.

    Accepts ints, NumPy integers and integral floats (``42.0``); rejects bools, ``42.5``, ``-1``, NaN.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"`{name}` must be a whole number of trials. Got {value!r}.")
    fval = float(value)
    if not math.isfinite(fval) or fval != math.floor(fval):
        raise ValueError(f"`{name}` must be a whole number (integer count). Got {value!r}.")
    ival = int(fval)
    if ival < 0:
        raise ValueError(f"`{name}` must be >= 0. Got {value!r}.")
    if not allow_zero and ival == 0:
        raise ValueError(f"`{name}` must be >= 1 (no trials means no estimate). Got {value!r}.")
    return ival


def successes_trials(successes: object, trials: object, *, prefix: str = "") -> tuple[int, int]:
    """Check a (successes, trials) pair: whole numbers, ``trials >= 1``, ``0 <= successes <= trials``."""
    k = count(f"{prefix}successes", successes)
    n = count(f"{prefix}trials", trials, allow_zero=False)
    if k > n:
        raise ValueError(
            f"`{prefix}successes` ({k}) cannot exceed `{prefix}trials` ({n}); check the argument order "
            "(successes first, then trials)."
        )
    return k, n


def level(value: object, name: str = "level") -> float:
    """Check a confidence level (or alpha, power) lies strictly inside (0, 1)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"`{name}` must be a number in (0, 1). Got {value!r}.")
    f = float(value)
    if not (0.0 < f < 1.0):
        raise ValueError(f"`{name}` must be in (0, 1), e.g. 0.95. Got {value!r}.")
    return f


def probability(value: object, name: str, *, open_interval: bool = False) -> float:
    """Check a probability lies in [0, 1] (or (0, 1) with ``open_interval``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise ValueError(f"`{name}` must be a probability in [0, 1]. Got {value!r}.")
    f = float(value)
    if open_interval and not (0.0 < f < 1.0):
        raise ValueError(f"`{name}` must be in (0, 1). Got {value!r}.")
    if not (0.0 <= f <= 1.0):
        raise ValueError(f"`{name}` must be in [0, 1]. Got {value!r}.")
    return f


ALTERNATIVES = ("two-sided", "greater", "less")


def alternative(value: object) -> str:
    """Check ``alternative`` is one of ``two-sided``, ``greater``, ``less`` (SciPy's spelling)."""
    if value not in ALTERNATIVES:
        raise ValueError(f"`alternative` must be one of {ALTERNATIVES}. Got {value!r}.")
    return str(value)


def binary_vector(name: str, values: object) -> np.ndarray:
    """Return a 1-D int array of 0/1 outcomes; accepts bools and 0/1 numbers, rejects anything else."""
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise ValueError(f"`{name}` must be a 1-D sequence of 0/1 outcomes. Got shape {arr.shape}.")
    if arr.size and not np.isin(arr, (0, 1)).all():
        bad = arr[~np.isin(arr, (0, 1))][:3].tolist()
        raise ValueError(f"`{name}` must hold only 0/1 (or False/True) outcomes. Got values such as {bad}.")
    return arr.astype(np.int64)
