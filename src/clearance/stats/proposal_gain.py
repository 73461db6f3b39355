"""What importance sampling over the operating conditions ζ can gain: measured, not assumed.

A rollout fails with probability p(ζ) given its conditions; the rest is the nuisance (seeds,
noise, the simulator's per-step draws), which no proposal over ζ moves. Plain sampling's
variance per rollout is p(1 − p), p = E_G p(ζ); a proposal q over ζ gives E_G[(g/q) p(ζ)] − p²,
least for q ∝ g √p(ζ): (E_G √p(ζ))² − p². So the best any proposal over ζ can gain is

    gain* = p(1 − p) / ((E_G √p(ζ))² − p²),

which depends on the law of p(ζ) under G, and that law shows in how often a failure's ζ fails
again: re-run each found failure K times with fresh nuisance, and the fraction that fail again
estimates s = E_G[p(ζ)²] / E_G[p(ζ)] (failures are size-biased draws of ζ). Two statements follow:

- **an upper bound** from s alone: by Hölder, E √p ≥ p^{3/2} / E[p²]^{1/2} = p / √s, so
  gain* ≤ (1 − p) s / (p (1 − s)) — the most any proposal over ζ could gain (∞ when every
  re-run fails: ζ decides);
- **the maximum-likelihood value**: the law of p(ζ) among failures fitted to the re-run counts —
  a Beta(a + 1, b) (the size-biased form of p(ζ) ~ Beta(a, b) under G), each failure's count
  beta-binomial — gives E*[p^{-1/2}] = B(a + ½, b) / B(a + 1, b) and, since E_G √p = p E*[p^{-1/2}],

      gain_ML = (1 − p) / (p (E*[p^{-1/2}]² − 1)).

Failures found by an importance-sampling proposal are weighted by g/q (their size bias is q's,
not G's). Where p(ζ) is the same for every ζ, s = p and both are 1: nothing over ζ helps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import optimize, special

from clearance.errors import InvalidInputError, expected

__all__ = ["ProposalGain", "best_gain", "proposal_gain", "upper_bound"]


@dataclass(frozen=True)
class ProposalGain:
    """What a proposal over ζ can gain over plain sampling, from re-runs of found failures."""

    #: s: the (weighted) fraction of re-runs of failures that failed again.
    refail_rate: float
    failures: int
    reruns_each: int
    #: (1 − p)s / (p(1 − s)): no proposal over ζ can gain more (∞ when s = 1).
    upper_bound: float
    #: The gain of the best proposal under the maximum-likelihood law of p(ζ) (None: no fit).
    ml_gain: float | None
    #: The bound at the upper end of s's 95 % interval (failures as the units): what "at most" can say.
    upper_bound_high: float = math.inf

    def describe(self) -> dict[str, float | int | None]:
        def finite(v: float | None) -> float | None:
            return None if v is None or math.isinf(v) else v
        return {"refail_rate": self.refail_rate, "failures_rerun": self.failures, "reruns_each": self.reruns_each,
                "upper_bound": finite(self.upper_bound), "upper_bound_high": finite(self.upper_bound_high),
                "ml_gain": finite(self.ml_gain)}


def best_gain(p_values: Sequence[float], probabilities: Sequence[float]) -> float:
    """gain* of a discrete law of p(ζ) under G (values and their probabilities): p(1 − p) / ((E √p)² − p²)."""
    v, w = np.asarray(p_values, dtype=float), np.asarray(probabilities, dtype=float)
    w = w / w.sum()  # weights of the values, as shares
    p = float(np.dot(w, v))
    if p * (1 - p) <= 0:  # every ζ fails, or none does: plain sampling's variance is already 0
        return 1.0
    # Hölder's bound from the same law caps what rounding can do where the excess is ~1e-16
    # (a law of one value: the excess is p(1 − p), computed as a difference of nearly equal numbers).
    cap = upper_bound(p, float(np.dot(w, v * v)) / p)
    excess = float(np.dot(w, np.sqrt(v))) ** 2 - p * p
    return cap if excess <= 0 else min(cap, p * (1 - p) / excess)


def upper_bound(p: float, s: float) -> float:
    """(1 − p)s / (p(1 − s)), at least 1 (G itself is a proposal), ∞ at s = 1: Hölder's bound on gain*."""
    if s >= 1:
        return math.inf
    return max(1.0, (1 - p) * s / (p * (1 - s))) if s > 0 else 1.0


def _size_biased_beta_fit(counts: np.ndarray, k: int, weights: np.ndarray) -> tuple[float, float] | None:
    """(a, b) of p(ζ) ~ Beta(a, b) under G maximizing Σ w_j log BetaBinomial(r_j; K, a + 1, b)."""
    def nll(theta: np.ndarray) -> float:
        a, b = np.exp(theta)
        ll = special.betaln(counts + a + 1, k - counts + b) - special.betaln(a + 1, b)
        return -float(np.dot(weights, ll))

    best = None
    for start in ((0.0, 0.0), (-2.0, 3.0), (1.0, 5.0)):
        fit = optimize.minimize(nll, np.array(start), method="Nelder-Mead",
                                options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 4000})
        if best is None or fit.fun < best.fun:
            best = fit
    if best is None or not np.all(np.isfinite(best.x)):
        return None
    a, b = (float(v) for v in np.exp(best.x))
    return (a, b) if math.isfinite(a) and math.isfinite(b) else None


def proposal_gain(p: float, refails: Sequence[int], reruns: int, weights: Sequence[float] | None = None
                  ) -> ProposalGain:
    """The bound and the ML gain (module docstring) from the estimate p and each found failure's
    count of failures among ``reruns`` re-runs (``weights``: g/q of each failure's draw)."""
    if not 0 < p < 1:
        raise InvalidInputError(expected("a failure probability in (0, 1)", p))
    if isinstance(reruns, bool) or not isinstance(reruns, int) or reruns < 1:
        raise InvalidInputError(expected("re-runs per failure ≥ 1", reruns))
    r = np.asarray(refails, dtype=float)
    w = np.ones(len(r)) if weights is None else np.asarray(weights, dtype=float)
    if not len(r) or w.shape != r.shape or np.any(w < 0) or not np.all(np.isfinite(w)) or w.sum() <= 0 \
            or np.any((r < 0) | (r > reruns) | (r != np.round(r))):
        raise InvalidInputError(expected("for each failure a count of 0 … re-runs and a weight ≥ 0", (refails, weights)))
    w = w / w.sum()
    s = float(np.dot(w, r) / reruns)
    # The failures are the units (a ζ's re-runs share it): s's standard error is between failures'.
    se = math.sqrt(float(np.dot(w, (r / reruns - s) ** 2)) / max(len(r) - 1, 1)) if len(r) > 1 else math.nan
    fit = _size_biased_beta_fit(r, reruns, w * len(r))
    ml = None
    if fit is not None:
        a, b = fit
        inverse_root = math.exp(special.betaln(a + 0.5, b) - special.betaln(a + 1, b))  # E*[p^-1/2]
        excess = inverse_root ** 2 - 1
        # G itself is a proposal (gain 1): a fitted law at odds with p cannot make it less.
        ml = math.inf if excess <= 0 else max(1.0, (1 - p) / (p * excess))
    high = min(1.0, s + 1.96 * se) if math.isfinite(se) else 1.0
    return ProposalGain(s, len(r), reruns, upper_bound(p, s), ml, upper_bound(p, high))
