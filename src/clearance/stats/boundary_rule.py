"""A rule given as a table of failure boundaries a(n), r(n): the optimal test's form
(``optimal.py``), and any boundary a user writes in a rule file."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_open_unit
from clearance.stats.posterior import BetaPrior
from clearance.stats.rule_base import (
    APPROVE_CODE,
    CONTINUE_CODE,
    REJECT_CODE,
    PosteriorRule,
    check_horizon,
)


class BoundaryRule(PosteriorRule):
    """A boundary table: approve when F_n ≤ a(n), reject when F_n ≥ r(n), for n = 1 … N_max.

    F_n = n − S_n is the number of unsafe rollouts. ``approve_max_failures[n − 1]`` is a(n)
    (−1: no approval at n), ``reject_min_failures[n − 1]`` is r(n) (n + 1: no rejection at
    n). ``clearance design --family optimal`` writes such tables (``optimal.py``); p0 (and,
    when given, the α, p1 and power it was designed for) are recorded with it, and the
    prior is only for reporting q_n: the table alone decides.

    >>> rule = BoundaryRule(0.95, approve_max_failures=[-1, -1, 0], reject_min_failures=[2, 1, 1])
    >>> rule.decide(successes=3, trials=3).value, rule.decide(successes=1, trials=2).value
    ('approve', 'reject')
    """

    name = "boundary"

    def __init__(self, p0: float, approve_max_failures: Sequence[int], reject_min_failures: Sequence[int],
                 max_rollouts: int | None = None, alpha: float | None = None, p1: float | None = None,
                 power: float | None = None, prior: BetaPrior | None = None) -> None:
        self.p0 = check_open_unit("p0", p0)
        self.approve_max_failures = _boundary_row("approve_max_failures", approve_max_failures)
        self.reject_min_failures = _boundary_row("reject_min_failures", reject_min_failures)
        big_n = len(self.approve_max_failures)
        if len(self.reject_min_failures) != big_n:
            raise InvalidInputError(expected(f"reject_min_failures of length {big_n} (as approve_max_failures)",
                                             len(self.reject_min_failures)))
        if max_rollouts is not None and check_count("max rollouts", max_rollouts, minimum=1) != big_n:
            raise InvalidInputError(expected(f"max_rollouts = {big_n}, the length of the boundary rows",
                                             max_rollouts))
        self.max_rollouts = check_horizon(1, big_n)[1]
        n = np.arange(1, big_n + 1)
        a, r = np.array(self.approve_max_failures), np.array(self.reject_min_failures)
        for name, bad, allowed in (("approve_max_failures", (a < -1) | (a > n), "−1 … n"),
                                   ("reject_min_failures", (r < 0) | (r > n + 1), "0 … n + 1"),
                                   ("a(n) < r(n)", a >= r, "a(n) < r(n)")):
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise InvalidInputError(expected(f"{name} in {allowed} at every n",
                                                 f"a({i + 1}) = {a[i]}, r({i + 1}) = {r[i]}"))
        self._approve, self._reject = np.concatenate([[-1], a]), np.concatenate([[1], r])
        deciding = np.flatnonzero((a >= 0) | (r <= n))
        self.min_rollouts = int(deciding[0]) + 1 if deciding.size else big_n
        self.design = {k: v for k, v in (("alpha", alpha), ("p1", p1), ("power", power)) if v is not None}
        for k, v in self.design.items():
            check_open_unit(k, v)
        self.alpha, self.p1, self.power = alpha, p1, power
        self.prior = prior if prior is not None else BetaPrior()

    def decide_array(self, successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
        trials = np.asarray(trials)
        failures = trials - np.asarray(successes)
        code = np.where(failures <= self._approve[trials], APPROVE_CODE,
                        np.where(failures >= self._reject[trials], REJECT_CODE, CONTINUE_CODE))
        return code.astype(np.int8)

    def parameters(self) -> dict[str, Any]:
        return {"p0": self.p0, "max_rollouts": self.max_rollouts,
                "approve_max_failures": list(self.approve_max_failures),
                "reject_min_failures": list(self.reject_min_failures), **self.design,
                "prior_alpha": self.prior.alpha, "prior_beta": self.prior.beta}

    def with_max_rollouts(self, max_rollouts: int) -> BoundaryRule:
        n = check_horizon(1, max_rollouts)[1]
        extra = range(len(self.approve_max_failures) + 1, n + 1)
        return BoundaryRule(self.p0, (self.approve_max_failures + tuple(-1 for _ in extra))[:n],
                            (self.reject_min_failures + tuple(k + 1 for k in extra))[:n],
                            alpha=self.alpha, p1=self.p1, power=self.power, prior=self.prior)

    def designed_for(self) -> dict[str, float]:
        return dict(self.design)

    def thresholds_text(self) -> str:
        designed = ""
        if self.design:
            designed = " designed for " + ", ".join(f"{ {'alpha': 'α'}.get(k, k)} {v:g}" for k, v in self.design.items())
        return (f"boundary table (approve F ≤ a(n), reject F ≥ r(n)){designed}, first decision at "
                f"n = {self.min_rollouts}, N_max = {self.max_rollouts}")

    def __hash__(self) -> int:
        return hash((self.p0, self.approve_max_failures, self.reject_min_failures, self.prior.alpha,
                     self.prior.beta, tuple(sorted(self.design.items()))))


def _boundary_row(name: str, values: object) -> tuple[int, ...]:
    if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or not values:
        raise InvalidInputError(expected(f"{name} to be a non-empty list of integers", values))
    return tuple(check_count(name, v, minimum=-1) for v in values)
