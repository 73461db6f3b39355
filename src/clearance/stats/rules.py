"""Decision rules on a stream of Bernoulli safety outcomes.

Every rule here decides from the pair (n, S_n) alone and is *monotone in S_n*: at each
n it approves for S_n ≥ a_n, rejects for S_n ≤ r_n and continues in between. That
shared shape is what lets one dynamic programme (``operating.py``) give the exact
operating characteristics of any of them, and lets one body of evidence be judged by
all of them.

- :class:`BayesianRule` — the paper's rule (eq:sequential_decision_rule, eq:stopping_time).
- :class:`EmpiricalRule` — plug-in p̂_N ≥ p0 at a fixed N.
- :class:`ClopperPearsonRule` — one-sided exact lower bound ≥ p0 at a fixed N.
- :class:`SuccessRunRule` — zero-failure demonstration, n = ⌈ln(1−C)/ln R⌉.
- :class:`SPRTRule` — Wald's sequential probability ratio test, truncated at N_max.
- :class:`BoundaryRule` — a table of failure boundaries a(n), r(n) (the optimal test's form).
"""

from __future__ import annotations

import enum
import functools
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import special

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_counts, check_open_unit
from clearance.stats.posterior import BetaPrior, approval_probability_array

#: Integer codes of a decision, used in lattice arrays.
APPROVE_CODE = 1
CONTINUE_CODE = 0
REJECT_CODE = -1


class Decision(str, enum.Enum):
    """Outcome of a decision rule after n rollouts."""

    APPROVE = "approve"
    REJECT = "reject"
    CONTINUE = "continue"

    @classmethod
    def from_code(cls, code: int) -> Decision:
        return {APPROVE_CODE: cls.APPROVE, REJECT_CODE: cls.REJECT}.get(int(code), cls.CONTINUE)

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class Thresholds:
    """Decision lattice of a monotone rule, for n = 0 … N_max.

    ``approve_min[n]``: smallest S that approves at n (n + 1 when none does);
    ``reject_max[n]``: largest S that rejects at n (−1 when none does).
    """

    approve_min: np.ndarray
    reject_max: np.ndarray


class DecisionRule(ABC):
    """A rule that maps (n, S_n) to approve / reject / continue, monotone in S_n."""

    #: Short name used by the CLI and in tables.
    name: str = "rule"
    #: The capability requirement p0 the rule is meant to certify.
    p0: float
    #: Decisions are not permitted before this many rollouts.
    min_rollouts: int
    #: The horizon: the rule stops here, undecided if it has not decided.
    max_rollouts: int

    @abstractmethod
    def decide_array(self, trials: np.ndarray, successes: np.ndarray) -> np.ndarray:
        """Decision codes for arrays of (n, S) with 1 ≤ n ≤ N_max, 0 ≤ S ≤ n (unchecked)."""

    @abstractmethod
    def statistic(self, successes: int, trials: int) -> float:
        """The rule's own evidence measure at (S, n) (q_n for the Bayesian rule)."""

    @abstractmethod
    def parameters(self) -> dict[str, Any]:
        """The rule's parameters as a JSON-ready mapping (stored with every campaign)."""

    def decide(self, successes: int, trials: int) -> Decision:
        """Decision after S safe rollouts out of n."""
        s, n = check_counts(successes, trials)
        if n == 0:
            return Decision.CONTINUE
        if n > self.max_rollouts:
            raise InvalidInputError(expected(f"trials ≤ the rule's horizon {self.max_rollouts}", n))
        return Decision.from_code(self.decide_array(np.array([n]), np.array([s]))[0])

    def thresholds(self) -> Thresholds:
        """The rule's decision lattice (cached: rules are immutable)."""
        return _thresholds(self)

    def describe(self) -> dict[str, Any]:
        return {"rule": self.name, **self.parameters()}

    @classmethod
    def from_parameters(cls, params: dict[str, Any]) -> DecisionRule:
        """The rule whose ``parameters()`` are ``params`` (a rule file, a ledger's rule)."""
        try:
            return cls(**params)
        except TypeError:
            raise InvalidInputError(expected(f"the {cls.name} rule's parameters", sorted(params))) from None

    # Rules are values: equal parameters, equal rules (used for caching and resume checks).
    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.describe() == self.describe()

    def __hash__(self) -> int:
        return hash((type(self).__name__, tuple(sorted(self.describe().items(), key=str))))

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.parameters().items())
        return f"{type(self).__name__}({args})"


@functools.lru_cache(maxsize=64)
def _thresholds(rule: DecisionRule) -> Thresholds:
    # Vectorized bisection over all n at once: for a rule monotone in S, "approves" is
    # non-decreasing in S and "rejects" non-increasing, so ~log2(N) evaluations of the
    # rule on an N-vector find both boundaries (instead of N²/2 evaluations).
    big_n = rule.max_rollouts
    n = np.arange(1, big_n + 1)

    def first_true(predicate: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
        lo = np.zeros_like(n)
        hi = n + 1  # "none" sentinel
        while True:
            active = lo < hi
            if not active.any():
                return lo
            mid = (lo + hi) // 2
            mid_eval = np.where(active, mid, 0)
            ok = predicate(n, mid_eval)
            hi = np.where(active & ok, mid, hi)
            lo = np.where(active & ~ok, mid + 1, lo)

    approve_min = first_true(lambda nn, ss: rule.decide_array(nn, ss) == APPROVE_CODE)
    first_not_reject = first_true(lambda nn, ss: rule.decide_array(nn, ss) != REJECT_CODE)
    reject_max = first_not_reject - 1
    # n = 0: nothing is decided.
    approve_min = np.concatenate([[1], approve_min])
    reject_max = np.concatenate([[-1], reject_max])
    if np.any(reject_max >= approve_min):
        raise InvalidInputError(expected("a rule whose approve and reject regions do not overlap", rule))
    approve_min.setflags(write=False)
    reject_max.setflags(write=False)
    return Thresholds(approve_min=approve_min, reject_max=reject_max)


#: The largest horizon a rule accepts: the exact programmes are O(N_max · band) and answer in
#: about a second at 10⁴; 10⁵ bounds any command's time to minutes, not hours.
MAX_HORIZON = 100_000


def _check_horizon(min_rollouts: object, max_rollouts: object) -> tuple[int, int]:
    n_max = check_count("max rollouts", max_rollouts, minimum=1)
    if n_max > MAX_HORIZON:
        raise InvalidInputError(expected(f"max rollouts ≤ {MAX_HORIZON}", n_max))
    n_min = check_count("min rollouts", min_rollouts, minimum=1)
    if n_min > n_max:
        raise InvalidInputError(expected(f"min rollouts ≤ max rollouts = {n_max}", n_min))
    return n_min, n_max


def capped_min_rollouts(given: int | None, default: int, max_rollouts: object) -> int:
    """N_min when none was given: the default capped at N_max, so a campaign of 10 rollouts is
    not refused over a default N_min of 30 its user never typed; a given N_min is kept as given
    (and checked against N_max with the rule)."""
    if given is not None:
        return given
    if isinstance(max_rollouts, int) and not isinstance(max_rollouts, bool):
        return min(default, max(1, max_rollouts))
    return default


class PosteriorRule(DecisionRule):
    """A rule that carries a Beta prior, so a campaign it decides reports q_n = P(p ≥ p0 | evidence)
    whatever decides it: the paper's rule (q_n against τ_A, τ_R) or a boundary table. These are
    the rules a validation campaign runs under."""

    prior: BetaPrior

    def approval_probability_array(self, trials: np.ndarray, successes: np.ndarray) -> np.ndarray:
        return approval_probability_array(successes, trials, self.p0, self.prior)

    def statistic(self, successes: int, trials: int) -> float:
        return float(self.approval_probability_array(np.array(trials), np.array(successes)))

    @classmethod
    def from_parameters(cls, params: dict[str, Any]) -> PosteriorRule:
        params = dict(params)  # the prior is stored as two numbers
        prior = BetaPrior(params.pop("prior_alpha", 1.0), params.pop("prior_beta", 1.0))
        try:
            return cls(prior=prior, **params)  # type: ignore[call-arg]  # each subclass takes a prior
        except TypeError:
            raise InvalidInputError(expected(f"the {cls.name} rule's parameters", sorted(params))) from None

    @abstractmethod
    def with_max_rollouts(self, max_rollouts: int) -> PosteriorRule:
        """The same decisions at every n, on a horizon of ``max_rollouts`` (cut, or extended
        with rows that decide nothing)."""

    @abstractmethod
    def thresholds_text(self) -> str:
        """The rule's thresholds in one line, for tables and summaries."""

    def q_thresholds(self) -> tuple[float, float] | None:
        """(τ_A, τ_R) when q_n itself decides; None when a boundary table does."""
        return None

    def designed_for(self) -> dict[str, float]:
        """The α, p1 and power a designed table records (empty for the paper's rule)."""
        return {}


class BayesianRule(PosteriorRule):
    """The paper's sequential rule (eq:sequential_decision_rule).

    Approve when q_n ≥ τ_A, reject when q_n ≤ τ_R, continue otherwise; no decision before
    N_min; at N_max an undecided campaign stops with "continue". Defaults are the paper's
    tab:validation_parameters.

    >>> rule = BayesianRule()
    >>> rule.decide(successes=30, trials=30).value   # q_30 = 1 − 0.95³¹ ≈ 0.80
    'continue'
    >>> rule.decide(successes=25, trials=30).value
    'reject'
    """

    name = "bayes"

    def __init__(
        self,
        p0: float = 0.95,
        tau_accept: float = 0.95,
        tau_reject: float = 0.05,
        prior: BetaPrior | None = None,
        min_rollouts: int = 30,
        max_rollouts: int = 100,
    ) -> None:
        self.p0 = check_open_unit("p0", p0)
        self.tau_accept = check_open_unit("tau-accept", tau_accept)
        self.tau_reject = check_open_unit("tau-reject", tau_reject)
        if self.tau_reject >= self.tau_accept:
            raise InvalidInputError(
                expected(f"tau-reject < tau-accept = {self.tau_accept}", self.tau_reject)
            )
        self.prior = prior if prior is not None else BetaPrior()
        self.min_rollouts, self.max_rollouts = _check_horizon(min_rollouts, max_rollouts)

    def decide_array(self, trials: np.ndarray, successes: np.ndarray) -> np.ndarray:
        q = self.approval_probability_array(trials, successes)
        code = np.where(q >= self.tau_accept, APPROVE_CODE, np.where(q <= self.tau_reject, REJECT_CODE, CONTINUE_CODE))
        return np.where(np.asarray(trials) >= self.min_rollouts, code, CONTINUE_CODE).astype(np.int8)

    def parameters(self) -> dict[str, Any]:
        return {
            "p0": self.p0,
            "tau_accept": self.tau_accept,
            "tau_reject": self.tau_reject,
            "prior_alpha": self.prior.alpha,
            "prior_beta": self.prior.beta,
            "min_rollouts": self.min_rollouts,
            "max_rollouts": self.max_rollouts,
        }

    def with_max_rollouts(self, max_rollouts: int) -> BayesianRule:
        return BayesianRule(self.p0, self.tau_accept, self.tau_reject, self.prior,
                            min(self.min_rollouts, max_rollouts), max_rollouts)

    def q_thresholds(self) -> tuple[float, float]:
        return self.tau_accept, self.tau_reject

    def thresholds_text(self) -> str:
        return (f"τ_A = {self.tau_accept:g}, τ_R = {self.tau_reject:g}, N_min = {self.min_rollouts}, "
                f"N_max = {self.max_rollouts}")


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

    def decide_array(self, trials: np.ndarray, successes: np.ndarray) -> np.ndarray:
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

    def decide_array(self, trials: np.ndarray, successes: np.ndarray) -> np.ndarray:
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
        self.min_rollouts, self.max_rollouts = _check_horizon(min_rollouts, max_rollouts)
        self._upper = math.log((1.0 - self.beta) / self.alpha)
        self._lower = math.log(self.beta / (1.0 - self.alpha))
        self._step_success = math.log(self.p1 / self.p0)
        self._step_failure = math.log((1.0 - self.p1) / (1.0 - self.p0))

    def log_likelihood_ratio(self, successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
        s = np.asarray(successes, dtype=float)
        return s * self._step_success + (np.asarray(trials) - s) * self._step_failure

    def decide_array(self, trials: np.ndarray, successes: np.ndarray) -> np.ndarray:
        llr = self.log_likelihood_ratio(successes, trials)
        code = np.where(llr >= self._upper, APPROVE_CODE, np.where(llr <= self._lower, REJECT_CODE, CONTINUE_CODE))
        return np.where(np.asarray(trials) >= self.min_rollouts, code, CONTINUE_CODE).astype(np.int8)

    def statistic(self, successes: int, trials: int) -> float:
        return float(self.log_likelihood_ratio(np.array(successes), np.array(trials)))

    def parameters(self) -> dict[str, Any]:
        return {"p0": self.p0, "p1": self.p1, "alpha": self.alpha, "beta": self.beta,
                "min_rollouts": self.min_rollouts, "max_rollouts": self.max_rollouts}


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
        self.max_rollouts = _check_horizon(1, big_n)[1]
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

    def decide_array(self, trials: np.ndarray, successes: np.ndarray) -> np.ndarray:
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
        n = _check_horizon(1, max_rollouts)[1]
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


#: The rule registry: name → class (its ``from_parameters`` rebuilds a described rule).
RULES: dict[str, type[DecisionRule]] = {
    cls.name: cls for cls in (BayesianRule, EmpiricalRule, ClopperPearsonRule, SuccessRunRule, SPRTRule, BoundaryRule)}
RULE_NAMES = tuple(RULES)


def rule_from_description(description: dict[str, Any]) -> DecisionRule:
    """The rule of ``rule.describe()`` (``{"rule": name, **parameters}``).

    Args:
        description: a rule's ``describe()`` (as a ledger stores it).

    Returns:
        The rule, equal to the one described.

    Raises:
        InvalidInputError: an unknown rule name or parameters it does not take.

    >>> rule_from_description(BayesianRule().describe()) == BayesianRule()
    True
    """
    params = dict(description)
    name = params.pop("rule", "bayes")
    if name not in RULES:
        raise InvalidInputError(expected(f"a rule among {list(RULES)}", name))
    return RULES[name].from_parameters(params)
