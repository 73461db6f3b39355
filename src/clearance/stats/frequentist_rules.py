"""The frequentist baselines a Bayesian approval is compared with: the plug-in estimate and the
Clopper–Pearson bound at a fixed N, the zero-failure success run, and Wald's SPRT truncated at
N_max — each a monotone rule on (n, S_n), so the exact OC of ``operating.py`` covers them."""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import Any

import numpy as np
from scipy import special

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_open_unit
from clearance.stats.rule_base import (
    APPROVE_CODE,
    CONTINUE_CODE,
    MAX_HORIZON,
    REJECT_CODE,
    DecisionRule,
    check_horizon,
)


class _FixedNRule(DecisionRule):
    """A rule that decides once, at n = N, and continues before."""

    def __init__(self, p0: float, rollouts: int) -> None:
        self.p0 = check_open_unit("p0", p0)
        n = check_count("rollouts", rollouts, minimum=1)
        if n > MAX_HORIZON:
            raise InvalidInputError(expected(f"rollouts ≤ {MAX_HORIZON}", n))
        self.min_rollouts = self.max_rollouts = n

    @abstractmethod
    def _approves(self, successes: np.ndarray, trials: int) -> np.ndarray: ...

    def decide_array(self, successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
        trials = np.asarray(trials)
        approve = self._approves(np.asarray(successes), self.max_rollouts)
        code = np.where(approve, APPROVE_CODE, REJECT_CODE)
        return np.where(trials == self.max_rollouts, code, CONTINUE_CODE).astype(np.int8)


class EmpiricalRule(_FixedNRule):
    """Plug-in rule: approve iff p̂_N = S_N / N ≥ p0 after exactly N rollouts.

    >>> EmpiricalRule(p0=0.95, rollouts=100).decide(95, 100).value
    'approve'
    """

    name = "empirical"

    def _approves(self, successes: np.ndarray, trials: int) -> np.ndarray:
        return successes / trials >= self.p0

    def statistic(self, successes: int, trials: int) -> float:
        return successes / trials if trials else float("nan")

    def parameters(self) -> dict[str, Any]:
        return {"p0": self.p0, "rollouts": self.max_rollouts}


class ClopperPearsonRule(_FixedNRule):
    """Approve iff the one-sided Clopper–Pearson lower bound at confidence c is ≥ p0.

    The lower bound is the c-level exact binomial bound L = B⁻¹(1−c; S, N−S+1), 0 at S = 0.

    >>> ClopperPearsonRule(p0=0.95, confidence=0.95, rollouts=100).decide(100, 100).value
    'approve'
    """

    name = "clopper-pearson"

    def __init__(self, p0: float = 0.95, confidence: float = 0.95, rollouts: int = 100) -> None:
        super().__init__(p0, rollouts)
        self.confidence = check_open_unit("confidence", confidence)

    def lower_bound(self, successes: np.ndarray, trials: int) -> np.ndarray:
        s = np.asarray(successes, dtype=float)
        with np.errstate(invalid="ignore"):
            bound = special.betaincinv(np.maximum(s, 1e-300), trials - s + 1.0, 1.0 - self.confidence)
        return np.where(s > 0, bound, 0.0)

    def _approves(self, successes: np.ndarray, trials: int) -> np.ndarray:
        return self.lower_bound(successes, trials) >= self.p0

    def statistic(self, successes: int, trials: int) -> float:
        return float(self.lower_bound(np.array(successes), trials))

    def parameters(self) -> dict[str, Any]:
        return {"p0": self.p0, "confidence": self.confidence, "rollouts": self.max_rollouts}


def success_run_length(reliability: float, confidence: float) -> int:
    """The smallest n with R^n ≤ 1 − C, decided in exact rational arithmetic near the boundary.

    The logarithm gives n to within one; where R^n and 1 − C are too close for floats to
    tell, the binary values of R and C are compared exactly, so the demonstrated confidence
    is never rounded down (R = 0.5, C = 0.75 → 2: 0.5² = 0.25 exactly).

    Args:
        reliability: R, in (0, 1).
        confidence: C, in (0, 1).

    Returns:
        The number of consecutive safe rollouts that demonstrates R at confidence C.

    Raises:
        InvalidInputError: R or C outside (0, 1).

    >>> success_run_length(0.95, 0.95), success_run_length(0.5, 0.75), success_run_length(0.9, 0.9)
    (59, 2, 22)
    """
    from fractions import Fraction

    reliability, confidence = check_open_unit("reliability", reliability), check_open_unit("confidence", confidence)
    estimate = math.log1p(-confidence) / math.log(reliability)
    n = max(1, math.ceil(estimate))
    if abs(estimate - round(estimate)) < 1e-6:  # floats cannot settle it: exact rationals
        r, miss = Fraction(reliability), 1 - Fraction(confidence)
        n = max(1, round(estimate))
        while n > 1 and r ** (n - 1) <= miss:
            n -= 1
        while r ** n > miss:
            n += 1
    return n


class SuccessRunRule(DecisionRule):
    """Zero-failure demonstration: n = ⌈ln(1−C) / ln R⌉ safe rollouts in a row.

    Rejects at the first unsafe rollout and approves once n consecutive rollouts were
    safe. Its horizon is its own n, not the Bayesian N_max.

    >>> SuccessRunRule(reliability=0.95, confidence=0.95).max_rollouts
    59
    """

    name = "success-run"

    def __init__(self, reliability: float = 0.95, confidence: float = 0.95) -> None:
        self.p0 = check_open_unit("reliability", reliability)
        self.confidence = check_open_unit("confidence", confidence)
        if math.log1p(-self.confidence) / math.log(self.p0) > MAX_HORIZON:
            raise InvalidInputError(expected(f"a success run of ≤ {MAX_HORIZON} rollouts",
                                             f"reliability {self.p0:g} at confidence {self.confidence:g}"))
        self.max_rollouts = success_run_length(self.p0, self.confidence)
        self.min_rollouts = 1

    def decide_array(self, successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
        trials = np.asarray(trials)
        successes = np.asarray(successes)
        code = np.where(successes < trials, REJECT_CODE,
                        np.where(trials >= self.max_rollouts, APPROVE_CODE, CONTINUE_CODE))
        return code.astype(np.int8)

    def statistic(self, successes: int, trials: int) -> float:
        # The demonstrated reliability at confidence C after n clean rollouts: (1−C)^(1/n).
        if trials == 0 or successes < trials:
            return 0.0
        return float((1.0 - self.confidence) ** (1.0 / trials))

    def parameters(self) -> dict[str, Any]:
        return {"reliability": self.p0, "confidence": self.confidence, "rollouts": self.max_rollouts}

    @classmethod
    def from_parameters(cls, params: dict[str, Any]) -> SuccessRunRule:
        params = dict(params)
        rollouts = params.pop("rollouts", None)
        rule = super().from_parameters(params)
        if rollouts is not None and rollouts != rule.max_rollouts:
            raise InvalidInputError(expected(f"rollouts = {rule.max_rollouts} for this reliability and confidence",
                                             rollouts))
        return rule  # type: ignore[return-value]


class SPRTRule(DecisionRule):
    """Wald's SPRT of H_bad: p = p0 against H_good: p = p1 > p0, truncated at N_max.

    Approving means accepting H_good. α bounds the probability of approving when p = p0
    (false approval at the requirement) and β of rejecting when p = p1. With
    LLR_n = S ln(p1/p0) + F ln((1−p1)/(1−p0)), approve when LLR_n ≥ ln((1−β)/α), reject
    when LLR_n ≤ ln(β/(1−α)); Wald's bounds hold only approximately once truncated.
    """

    name = "sprt"

    def __init__(
        self,
        p0: float = 0.95,
        p1: float = 0.99,
        alpha: float = 0.05,
        beta: float = 0.10,
        min_rollouts: int = 1,
        max_rollouts: int = 100,
    ) -> None:
        self.p0 = check_open_unit("p0", p0)
        self.p1 = check_open_unit("sprt p1", p1)
        if self.p1 <= self.p0:
            raise InvalidInputError(expected(f"sprt p1 > p0 = {self.p0}", self.p1))
        self.alpha = check_open_unit("sprt alpha", alpha)
        self.beta = check_open_unit("sprt beta", beta)
        if self.alpha + self.beta >= 1.0:
            raise InvalidInputError(expected("sprt alpha + beta < 1", self.alpha + self.beta))
        self.min_rollouts, self.max_rollouts = check_horizon(min_rollouts, max_rollouts)
        self._upper = math.log((1.0 - self.beta) / self.alpha)
        self._lower = math.log(self.beta / (1.0 - self.alpha))
        self._step_success = math.log(self.p1 / self.p0)
        self._step_failure = math.log((1.0 - self.p1) / (1.0 - self.p0))

    def log_likelihood_ratio(self, successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
        s = np.asarray(successes, dtype=float)
        return s * self._step_success + (np.asarray(trials) - s) * self._step_failure

    def decide_array(self, successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
        llr = self.log_likelihood_ratio(successes, trials)
        code = np.where(llr >= self._upper, APPROVE_CODE, np.where(llr <= self._lower, REJECT_CODE, CONTINUE_CODE))
        return np.where(np.asarray(trials) >= self.min_rollouts, code, CONTINUE_CODE).astype(np.int8)

    def statistic(self, successes: int, trials: int) -> float:
        return float(self.log_likelihood_ratio(np.array(successes), np.array(trials)))

    def parameters(self) -> dict[str, Any]:
        return {"p0": self.p0, "p1": self.p1, "alpha": self.alpha, "beta": self.beta,
                "min_rollouts": self.min_rollouts, "max_rollouts": self.max_rollouts}
