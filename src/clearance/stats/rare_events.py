"""Rare-event estimation of P_G(fail): importance sampling and its diagnostics (beyond the paper).

The paper lists rare-event reliability estimation as future work. Rollouts drawn from a
proposal q over the operating conditions ζ (the nuisance — reset seed, sensor noise — still
from the seed tree) give the unbiased estimate

    P̂ = (1/n) Σ 1{fail_i} w_i,   w_i = g(ζ_i) / q(ζ_i),

whose standard error is the sample standard deviation of 1{fail}·w over √n. A plain Monte
Carlo estimate reaches the same standard error with p(1 − p)/se² rollouts, the number an
efficiency claim is measured against. An estimate is only as good as its weights: with few
failures, or one weight carrying most of the sum, the standard error itself is unreliable,
so ``importance_sampling_estimate`` then gives no number, and says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected

#: Failures an importance-sampling estimate needs before its standard error means anything.
MIN_FAILURES = 10
#: The effective number of failures (Kish, over the failures' weights) below which weights
#: are too uneven for the standard error to be trusted.
MIN_EFFECTIVE_FAILURES = 8.0
#: The largest share of the estimate one rollout may carry.
MAX_WEIGHT_SHARE = 0.25


@dataclass(frozen=True)
class RareEventEstimate:
    """P̂(fail) with its uncertainty and the diagnostics that license it."""

    estimate: float | None
    standard_error: float | None
    relative_standard_error: float | None
    confidence_interval: tuple[float, float] | None
    confidence: float
    #: Rollouts in the estimate, and all rollouts spent (those that adapted the proposal too).
    rollouts: int
    spent: int
    failures: int
    #: Kish's effective sample size of the failures' weights, (Σ w)² / Σ w².
    effective_failures: float
    #: The largest share of Σ 1{fail}·w carried by a single rollout.
    largest_weight_share: float
    #: Plain Monte Carlo rollouts for the same standard error: p̂(1 − p̂) / se².
    plain_rollouts_for_same_error: float | None
    #: Why no estimate is given (diagnostics failed), else None.
    refusal: str | None

    def describe(self) -> dict[str, object]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def _check(failed: np.ndarray, log_weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = np.asarray(failed, dtype=bool)
    lw = np.asarray(log_weights, dtype=float)
    if f.ndim != 1 or f.shape != lw.shape:
        raise InvalidInputError(expected("failure flags and log weights of one shape (n,)", (f.shape, lw.shape)))
    if np.any(np.isnan(lw)) or np.any(lw == math.inf):
        raise InvalidInputError(expected("finite log weights (rollouts inside the proposal's support)",
                                         "nan or +inf"))
    return f, lw


def importance_sampling_estimate(failed: np.ndarray, log_weights: np.ndarray, confidence: float = 0.95,
                                 spent: int | None = None) -> RareEventEstimate:
    """The IS estimate of P(fail) from failure flags and log g/q (both shape (n,)).

    With all weights 1 (log weights 0) it is the plain Monte Carlo estimate, checked by the
    same rules. The interval is the normal one, P̂ ± z·se, cut at 0: the diagnostics refuse
    the cases (few failures, dominant weights) where that approximation fails.

    >>> e = importance_sampling_estimate(np.r_[np.ones(20), np.zeros(980)], np.zeros(1000))
    >>> e.estimate, round(e.plain_rollouts_for_same_error)  # n − 1: the standard error uses ddof = 1
    (0.02, 999)
    """
    if not 0 < confidence < 1:
        raise InvalidInputError(expected("a confidence level in (0, 1)", confidence))
    f, lw = _check(failed, log_weights)
    n = int(f.size)
    spent = n if spent is None else max(int(spent), n)
    contributions = np.where(f, np.exp(np.where(f, lw, 0.0)), 0.0) if n else np.zeros(0)
    failures = int(f.sum())
    total = float(contributions.sum())
    effective = float(total**2 / np.sum(contributions**2)) if total > 0 else 0.0
    share = float(contributions.max() / total) if total > 0 else 0.0
    if n == 0:
        return RareEventEstimate(None, None, None, None, confidence, 0, spent, 0, 0.0, 0.0, None,
                                 "the budget ended before the proposal stopped adapting")
    refusal = _refusal(failures, effective, share)
    if total == 0 or refusal is not None:
        return RareEventEstimate(None, None, None, None, confidence, n, spent, failures, effective, share, None,
                                 refusal or ("no failure among the rollouts: nothing to estimate" if n else
                                             "the budget ended before the proposal stopped adapting"))
    p = total / n
    se = float(np.std(contributions, ddof=1) / math.sqrt(n)) if n > 1 else math.inf
    from scipy.stats import norm  # here, not at import: scipy.stats costs every CLI call ~0.45 s

    z = float(norm.ppf(0.5 + confidence / 2))
    plain = p * (1 - p) / se**2 if se > 0 else math.inf
    return RareEventEstimate(p, se, se / p, (max(0.0, p - z * se), min(1.0, p + z * se)), confidence, n,
                             spent, failures, effective, share, plain, None)


def _refusal(failures: int, effective: float, share: float) -> str | None:
    if failures == 0:
        return None
    if failures < MIN_FAILURES:
        return f"expected at least {MIN_FAILURES} failures for a standard error to mean anything, got {failures}"
    if effective < MIN_EFFECTIVE_FAILURES:
        return (f"expected the failures' weights to be even enough (an effective {MIN_EFFECTIVE_FAILURES:g} failures "
                f"or more), got an effective {effective:.1f} of {failures}: the proposal misses part of the failure region")
    if share > MAX_WEIGHT_SHARE:
        return (f"expected no rollout to carry over {MAX_WEIGHT_SHARE:.0%} of the estimate, got one carrying "
                f"{share:.0%}: the proposal misses part of the failure region")
    return None


def rollouts_for_relative_error(p: float, relative_standard_error: float) -> float:
    """Plain Monte Carlo rollouts whose estimate of p has this relative standard error:
    (1 − p) / (p · rse²)."""
    if not 0 < p < 1 or not relative_standard_error > 0:
        raise InvalidInputError(expected("0 < p < 1 and a relative standard error > 0", (p, relative_standard_error)))
    return (1 - p) / (p * relative_standard_error**2)
