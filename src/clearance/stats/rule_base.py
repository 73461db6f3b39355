"""What every decision rule is: a decision per (n, S_n) that is monotone in S_n (approve at or
above a_n, reject at or below r_n), its thresholds, its horizon, and the posterior rules'
common shape (a prior, a threshold p0, and an approval probability to report). The rules
themselves are ``rules.py`` (the paper's), ``frequentist_rules.py`` and ``boundary_rule.py``.
"""

from __future__ import annotations

import enum
import functools
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_counts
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
    def decide_array(self, successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
        """Decision codes for arrays of (S, n) with 1 ≤ n ≤ N_max, 0 ≤ S ≤ n (unchecked): the argument
        order of ``decide(successes, trials)``."""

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
        return Decision.from_code(self.decide_array(np.array([s]), np.array([n]))[0])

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

    approve_min = first_true(lambda nn, ss: rule.decide_array(ss, nn) == APPROVE_CODE)
    first_not_reject = first_true(lambda nn, ss: rule.decide_array(ss, nn) != REJECT_CODE)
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


def check_horizon(min_rollouts: object, max_rollouts: object) -> tuple[int, int]:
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
