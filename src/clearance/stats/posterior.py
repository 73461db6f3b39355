"""Beta–Bernoulli posterior over the safe-landing probability (paper, sec:bayesian).

All tail probabilities are computed with the regularized incomplete beta function and
its complement directly (``betainc`` / ``betaincc``), never as ``1 - x`` with x ≈ 1, so
an approval probability of 1 - 1e-30 keeps its false-approval risk of 1e-30.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import (
    check_counts,
    check_open_unit,
    check_positive_finite,
)

#: The largest prior pseudo-count accepted.
MAX_PRIOR_WEIGHT = 1e9


@dataclass(frozen=True)
class BetaPrior:
    """Beta(α0, β0) prior on the capability p (paper: α0 = β0 = 1, uniform).

    >>> BetaPrior().alpha, BetaPrior().beta
    (1.0, 1.0)
    """

    alpha: float = 1.0
    beta: float = 1.0

    def __post_init__(self) -> None:
        for name in ("alpha", "beta"):
            value = check_positive_finite(f"prior {name}", getattr(self, name))
            if value > MAX_PRIOR_WEIGHT:  # a prior worth more than 10⁹ rollouts is no prior: it overflows
                raise InvalidInputError(expected(f"prior {name} ≤ {MAX_PRIOR_WEIGHT:g}", value))
            object.__setattr__(self, name, value)

    def update(self, successes: int, trials: int) -> Posterior:
        """Conjugate update after S successes in n trials (eq:beta_posterior)."""
        s, n = check_counts(successes, trials)
        return Posterior(prior=self, successes=s, failures=n - s)


@dataclass(frozen=True)
class Posterior:
    """Posterior Beta(α0 + S, β0 + F) after S safe and F unsafe rollouts (eq:beta_posterior).

    >>> post = BetaPrior(1, 1).update(successes=100, trials=100)
    >>> round(post.approval_probability(0.95), 4)   # 1 - 0.95**101
    0.9944
    """

    prior: BetaPrior
    successes: int
    failures: int

    @property
    def trials(self) -> int:
        return self.successes + self.failures

    @property
    def alpha(self) -> float:
        return self.prior.alpha + self.successes

    @property
    def beta(self) -> float:
        return self.prior.beta + self.failures

    @property
    def mean(self) -> float:
        """E[p | D_n] = (α0 + S) / (α0 + β0 + n)."""
        return self.alpha / (self.alpha + self.beta)

    @property
    def variance(self) -> float:
        """Var(p | D_n) = (α0+S)(β0+F) / ((α0+β0+n)² (α0+β0+n+1))."""
        a, b = self.alpha, self.beta
        return a * b / ((a + b) ** 2 * (a + b + 1.0))

    def credible_interval(self, level: float = 0.95) -> tuple[float, float]:
        """Equal-tailed credible interval holding ``level`` of the posterior mass."""
        level = check_open_unit("credible level", level)
        tail = (1.0 - level) / 2.0
        lo = float(special.betaincinv(self.alpha, self.beta, tail))
        # The upper quantile from the complement keeps precision when it is near 1.
        hi = float(special.betainccinv(self.alpha, self.beta, tail))
        return lo, hi

    def approval_probability(self, p0: float) -> float:
        """q_n = P(p ≥ p0 | D_n) = 1 − F_Beta(p0; α0+S, β0+F) (eq:posterior_approval_probability)."""
        return approval_probability(self.successes, self.trials, p0, self.prior)

    def false_approval_risk(self, p0: float) -> float:
        """r_n = P(p < p0 | D_n) = 1 − q_n (sec:bayesian, subsec:false_approval)."""
        return false_approval_risk(self.successes, self.trials, p0, self.prior)

    def pdf(self, p: np.ndarray) -> np.ndarray:
        """Posterior density on a grid of p (for plots)."""
        p = np.asarray(p, dtype=float)
        a, b = self.alpha, self.beta
        with np.errstate(divide="ignore", invalid="ignore"):
            logpdf = special.xlog1py(b - 1.0, -p) + special.xlogy(a - 1.0, p) - special.betaln(a, b)
        return np.exp(logpdf)


def posterior(successes: int, trials: int, prior: BetaPrior | tuple[float, float] | None = None) -> Posterior:
    """The Beta posterior of the capability after ``successes`` safe of ``trials`` rollouts (eq:beta_posterior).

    Args:
        successes: S, the number of safe rollouts.
        trials: n, the number of rollouts.
        prior: a BetaPrior, an (α0, β0) pair, or None for the uniform Beta(1, 1).

    Returns:
        Posterior Beta(α0 + S, β0 + n − S).

    Raises:
        InvalidInputError: counts that are not 0 ≤ S ≤ n, or a prior that is not positive.

    >>> round(posterior(98, 100).approval_probability(0.95), 4)
    0.8858
    """
    s, n = check_counts(successes, trials)
    if prior is None:
        prior = BetaPrior()
    elif not isinstance(prior, BetaPrior):
        prior = BetaPrior(*prior)
    return prior.update(s, n)


def approval_probability(
    successes: int, trials: int, p0: float, prior: BetaPrior | None = None
) -> float:
    """Posterior approval probability q_n (eq:posterior_approval_probability).

    With a uniform prior and all rollouts safe, q_n = 1 − p0^(n+1).

    Args:
        successes: S, safe rollouts among ``trials``.
        trials: n ≥ 0.
        p0: the required capability, in (0, 1).
        prior: the Beta prior (default Beta(1, 1), the paper's).

    Returns:
        q_n = P(p ≥ p0 | S, n) = 1 − F_Beta(p0; α0 + S, β0 + n − S).

    Raises:
        InvalidInputError: counts that are not integers with 0 ≤ S ≤ n, or p0 outside (0, 1).

    >>> round(approval_probability(30, 30, 0.95), 6) == round(1 - 0.95**31, 6)
    True
    """
    s, n = check_counts(successes, trials)
    p0 = check_open_unit("p0", p0)
    prior = prior if prior is not None else BetaPrior()
    return float(special.betaincc(prior.alpha + s, prior.beta + (n - s), p0))


def false_approval_risk(
    successes: int, trials: int, p0: float, prior: BetaPrior | None = None
) -> float:
    """Posterior false-approval risk 1 − q_n = F_Beta(p0; α0+S, β0+F), computed directly.

    Args:
        successes, trials: S safe of n rollouts.
        p0: the required capability.
        prior: the Beta prior (default uniform).

    Returns:
        P(p < p0 | evidence), accurate where q_n rounds to 1.

    Raises:
        InvalidInputError: counts that are not 0 ≤ S ≤ n, or p0 outside (0, 1).
    """
    s, n = check_counts(successes, trials)
    p0 = check_open_unit("p0", p0)
    prior = prior if prior is not None else BetaPrior()
    return float(special.betainc(prior.alpha + s, prior.beta + (n - s), p0))


def approval_probability_array(
    successes: np.ndarray, trials: np.ndarray, p0: float, prior: BetaPrior
) -> np.ndarray:
    """Vectorized q over arrays of (S, n), unchecked: for the lattice computations."""
    s = np.asarray(successes, dtype=float)
    n = np.asarray(trials, dtype=float)
    return special.betaincc(prior.alpha + s, prior.beta + (n - s), p0)
