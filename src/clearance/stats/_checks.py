"""Argument checks shared by the statistics core.

Counts accept any integral number (``int``, ``np.int64``, ``3.0``) but not ``True``
or ``2.5``; probabilities must lie strictly inside (0, 1).
"""

from __future__ import annotations

import math
import numbers

from clearance.errors import InvalidInputError, expected


def check_count(name: str, value: object, *, minimum: int = 0) -> int:
    """Return ``value`` as an ``int`` if it is an integral number ≥ ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidInputError(expected(f"{name} to be an integer ≥ {minimum}", value))
    if not math.isfinite(float(value)) or float(value) != int(value):  # type: ignore[call-overload]
        raise InvalidInputError(expected(f"{name} to be an integer ≥ {minimum}", value))
    ivalue = int(value)  # type: ignore[call-overload]  # exact for ints of any size
    if ivalue < minimum:
        raise InvalidInputError(expected(f"{name} to be an integer ≥ {minimum}", value))
    return ivalue


def check_open_unit(name: str, value: object) -> float:
    """Return ``value`` as a float if it lies strictly inside (0, 1)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidInputError(expected(f"{name} in (0, 1)", value))
    fvalue = float(value)
    if not (0.0 < fvalue < 1.0):
        raise InvalidInputError(expected(f"{name} in (0, 1)", value))
    return fvalue


def check_positive_finite(name: str, value: object) -> float:
    """Return ``value`` as a float if it is finite and > 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidInputError(expected(f"{name} to be a finite number > 0", value))
    fvalue = float(value)
    if not (math.isfinite(fvalue) and fvalue > 0.0):
        raise InvalidInputError(expected(f"{name} to be a finite number > 0", value))
    return fvalue


def check_counts(successes: object, trials: object) -> tuple[int, int]:
    """Check a pair (S, n) with 0 ≤ S ≤ n; return them as ints."""
    n = check_count("trials", trials)
    s = check_count("successes", successes)
    if s > n:
        raise InvalidInputError(expected(f"successes ≤ trials = {n}", s))
    return s, n
