"""``check_spec``: constraints that cannot decide anything on a domain (issue 33, item 1).

A spec judges a controller only through constraints that some rollout can pass and some can
fail. A bound outside the range a quantity can take — ``obs.1.max_abs ≤ 0.07`` on an
environment that clips that velocity to ±0.07, ``length ≤ 500`` under a 500-step time limit —
holds for every rollout: it reads as a requirement and checks nothing. One that no value meets
rejects every controller. A domain says what range each quantity can take
(``quantity_ranges()``: from its observation space, its time limit, the flags' 0/1), and this
check compares each constraint with it, before the first rollout.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from clearance.safety.spec import Constraint, SafetySpec

#: A quantity's possible values, as (lowest, highest); ±inf where unbounded.
Range = tuple[float, float]


@dataclass(frozen=True)
class SpecWarning:
    """One constraint that cannot decide: it ``cannot fail`` or ``cannot pass`` on the domain."""

    constraint: str
    quantity: str
    problem: str
    why: str

    def line(self) -> str:
        return f"constraint {self.constraint} {self.problem}: {self.why}"


def check_spec(spec: SafetySpec, ranges: Mapping[str, Range]) -> list[SpecWarning]:
    """The constraints of ``spec`` whose outcome is fixed by the ranges its quantities can take."""
    found = []
    for c in spec.constraints:
        if c.quantity not in ranges:
            continue
        low, high = ranges[c.quantity]
        problem = _problem(c, low, high)
        if problem is not None:
            where = f"{c.quantity} is always {_fmt(low)}" if low == high else \
                f"{c.quantity} lies in [{_fmt(low)}, {_fmt(high)}]"
            found.append(SpecWarning(c.name, c.quantity, problem, f"{c.text()}, and {where}"))
    return found


#: Ranges come from float32 spaces: a bound this close (relatively) to a range's end is at it
#: (``obs.1.max_abs ≤ 0.07`` under a float32 ±0.07 clip fails only on the clip's last bit).
TOLERANCE = 2.0 ** -20


def _problem(c: Constraint, low: float, high: float) -> str | None:
    """``cannot fail`` when every value in [low, high] holds, ``cannot pass`` when none does."""
    def tol(x: float) -> float:
        return TOLERANCE * max(1.0, abs(x)) if math.isfinite(x) else 0.0

    if c.kind == "min":
        fails_none, passes_none = low >= c.bound - tol(c.bound), high < c.bound - tol(c.bound)
    elif c.kind == "max":
        fails_none, passes_none = high <= c.bound + tol(c.bound), low > c.bound + tol(c.bound)
    else:  # |q − target| ≤ bound
        reach = max(abs(low - c.target), abs(high - c.target))
        fails_none = reach <= c.bound + tol(c.bound)
        passes_none = high < c.target - c.bound - tol(c.bound) or low > c.target + c.bound + tol(c.bound)
    if fails_none:
        return "cannot fail"
    return "cannot pass" if passes_none else None


def _fmt(x: float) -> str:
    return "∞" if x == math.inf else "−∞" if x == -math.inf else f"{x:g}"

