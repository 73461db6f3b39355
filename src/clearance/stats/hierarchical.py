"""Approval that holds in every regime: a hierarchical Beta–binomial model over operating
regimes, computed exactly on a grid (beyond the paper, which names hierarchical Bayesian
approval as future work).

Regime k's capability p_k ~ Beta(μκ, (1 − μ)κ): μ is the capability the regimes share, κ how
alike they are (κ → ∞: one capability for all; small κ: each regime nearly on its own).
Hyperprior: μ uniform on (0, 1), log κ uniform on [log 5, log 10⁵] — weak, and proper; κ ≥ 5
keeps each Beta(μκ, (1 − μ)κ) from piling its mass at 0 and 1 (a smaller κ makes an unseen
regime look near-perfect: with one regime and 30 of 30 safe, κ down to 0.01 gives P(p ≥ 0.95)
= 0.97 where the paper's uniform prior gives 0.80; κ ≥ 5 gives 0.84), while still letting
regimes differ widely (μ = 0.96, κ = 5: a regime's sd is 0.08). Given (μ, κ) the regimes are
independent and conjugate, so with S_k of n_k safe in regime k

    π(μ, κ | data) ∝ π(μ) π(κ) Π_k B(μκ + S_k, (1 − μ)κ + F_k) / B(μκ, (1 − μ)κ),
    p_k | μ, κ, data ~ Beta(μκ + S_k, (1 − μ)κ + F_k),

and every posterior quantity is a weighted sum over the grid (no Monte Carlo, no MCMC):

    P(p_k ≥ p0 for every k | data) = Σ_grid w(μ, κ) Π_k P(Beta(μκ + S_k, (1 − μ)κ + F_k) ≥ p0).

The grid: Gauss–Legendre panels in logit μ split at logit p0 (as κ grows, P(p_k ≥ p0) becomes
a step in μ at p0, which a panel edge resolves and a single panel does not) and in log κ; its
error is below 10⁻⁶ in P(every regime fit) and 10⁻⁵ per regime against a grid 20 times finer
(``tests/stats/test_hierarchical.py``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import special

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_counts, check_open_unit
from clearance.stats.rules import Decision

__all__ = ["KAPPA_RANGE", "Overdispersion", "RegimePosterior", "RegimeRule", "overdispersion", "regime_posterior"]

#: The concentration's range (log-uniform prior).
KAPPA_RANGE = (5.0, 1e5)
#: Panel edges in logit μ, relative to logit p0, and nodes per panel (logit μ, log κ).
_MU_OFFSETS = (-4.0, -1.0, -0.25, 0.0, 0.25, 1.0, 4.0)
_KAPPA_EDGES = (5.0, 50.0, 1e3, 1e5)
NODES = (12, 6)


@dataclass(frozen=True)
class RegimePosterior:
    #: P(p_k ≥ p0 for every regime k | data): what the regime rule decides on.
    all_fit: float
    #: Per regime: P(p_k ≥ p0 | data) and the posterior mean of p_k (partially pooled).
    fit: tuple[float, ...]
    mean: tuple[float, ...]
    #: Posterior mean of the shared capability μ and posterior median of κ.
    mu_mean: float
    kappa_median: float
    #: Posterior variance of μ and P(μ ≥ p0 | data): the population of regimes (a scenario
    #: library's scenarios beyond those run) and how sure the data make it.
    mu_var: float = 0.0
    mu_fit: float = 0.0

    @property
    def blocking(self) -> int:
        """The regime least likely to be fit: the one that blocks approval."""
        return int(np.argmin(self.fit))


@dataclass(frozen=True)
class Overdispersion:
    """Between-group variance of clustered Bernoulli outcomes (a scenario suite's rollouts,
    grouped by scenario): the intra-class correlation ρ (ANOVA estimator, Fleiss), Kish's
    design effect 1 + (n₀ − 1)ρ and the effective number of rollouts N / deff — what the
    rollouts are worth as an i.i.d. sample of the scenarios' population — with the χ² test of
    homogeneity's p-value (small: the groups differ beyond binomial noise)."""

    icc: float
    design_effect: float
    effective_rollouts: float
    p_value: float


def overdispersion(successes: Sequence[int], trials: Sequence[int]) -> Overdispersion:
    """ρ̂ = (MSB − MSW) / (MSB + (n₀ − 1) MSW), truncated at 0, with MSB = Σ n_i (p̂_i − p̄)² / (k − 1),
    MSW = Σ n_i p̂_i (1 − p̂_i) / (N − k), n₀ = (N − Σ n_i² / N) / (k − 1); groups of no rollouts
    are left out.

    >>> round(overdispersion([10, 10, 10], [10, 10, 10]).design_effect, 3)
    1.0
    """
    from scipy import stats

    pairs = [check_counts(s, n) for s, n in zip(successes, trials, strict=True) if n > 0]
    total, k = sum(n for _, n in pairs), len(pairs)
    if k < 2 or total <= k:
        return Overdispersion(0.0, 1.0, float(total), 1.0)
    p_bar = sum(s for s, _ in pairs) / total
    msb = sum(n * (s / n - p_bar) ** 2 for s, n in pairs) / (k - 1)
    msw = sum(s * (n - s) / n for s, n in pairs) / (total - k)
    n0 = (total - sum(n * n for _, n in pairs) / total) / (k - 1)
    denominator = msb + (n0 - 1) * msw
    icc = max(0.0, (msb - msw) / denominator) if denominator > 0 else 0.0
    deff = 1.0 + (n0 - 1) * icc
    chi2 = 0.0 if p_bar in (0.0, 1.0) else sum(n * (s / n - p_bar) ** 2 for s, n in pairs) / (p_bar * (1 - p_bar))
    return Overdispersion(icc, deff, total / deff, float(stats.chi2.sf(chi2, k - 1)))


def _panels(edges: Sequence[float], n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    lo, hi = np.asarray(edges[:-1])[:, None], np.asarray(edges[1:])[:, None]
    return (lo + (hi - lo) * (x + 1) / 2).ravel(), (w * (hi - lo) / 2).ravel()


def _grid(p0: float, nodes: tuple[int, int], kappa_range: tuple[float, float]
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes μ (column), κ (row) and the log of hyperprior × quadrature weight × Jacobian."""
    centre = math.log(p0 / (1 - p0))
    mu_edges = [-12.0, *(centre + d for d in _MU_OFFSETS), 12.0]
    logit, w_logit = _panels(sorted(mu_edges), nodes[0])
    lo, hi = (math.log(k) for k in kappa_range)
    kappa_edges = [lo, *(math.log(k) for k in _KAPPA_EDGES[1:-1] if lo < math.log(k) < hi), hi]
    log_kappa, w_kappa = _panels(kappa_edges, nodes[1])
    mu = special.expit(logit)
    # π(μ) = 1 with dμ = μ(1 − μ) d logit μ; log κ uniform: its density is constant in d log κ.
    log_w = (np.log(w_logit) + np.log(mu) + np.log1p(-mu))[:, None] + np.log(w_kappa)[None, :]
    return mu[:, None], np.exp(log_kappa)[None, :], log_w


def regime_posterior(successes: Sequence[int], trials: Sequence[int], p0: float, *,
                     nodes: tuple[int, int] = NODES, kappa_range: tuple[float, float] = KAPPA_RANGE
                     ) -> RegimePosterior:
    """The hierarchical posterior of K regimes' capabilities (module docstring).

    >>> r = regime_posterior([99, 99, 99, 85], [100, 100, 100, 100], 0.95)
    >>> r.blocking, r.all_fit < 0.01
    (3, True)
    """
    if len(successes) != len(trials) or not len(trials):
        raise InvalidInputError(expected("successes and trials for each of ≥ 1 regimes", (successes, trials)))
    pairs = tuple(check_counts(s, n) for s, n in zip(successes, trials))
    return _posterior(pairs, check_open_unit("p0", p0), tuple(nodes), tuple(kappa_range))


@functools.lru_cache(maxsize=256)
def _posterior(pairs: tuple[tuple[int, int], ...], p0: float, nodes: tuple[int, int],
               kappa_range: tuple[float, float]) -> RegimePosterior:
    """``regime_posterior`` on checked counts, kept per process: a campaign allocating to regimes
    asks for the same look twice (its stopping rule, then the next block's allocation), and a
    look costs ~30 ms (the incomplete beta function at every node of every regime)."""
    mu, kappa, log_w = _grid(p0, nodes, kappa_range)
    a, b = mu * kappa, (1 - mu) * kappa
    prior_beta = special.betaln(a, b)
    log_post = log_w + sum(special.betaln(a + s, b + n - s) - prior_beta for s, n in pairs)
    w = np.exp(log_post - log_post.max())
    w /= w.sum()
    fit = [special.betaincc(a + s, b + n - s, p0) for s, n in pairs]
    mean = [(a + s) / (kappa + n) for s, n in pairs]
    k_weights = w.sum(axis=0)
    order = np.argsort(kappa.ravel())
    at = int(np.searchsorted(np.cumsum(k_weights[order]), 0.5))
    median = float(kappa.ravel()[order][min(at, len(order) - 1)])
    mu_mean = float(np.sum(w * mu))
    mu_var = float(np.sum(w * (mu - mu_mean) ** 2))
    mu_fit = float(np.sum(w * (mu >= p0)))  # a panel edge lies at p0: no node straddles it
    return RegimePosterior(float(np.sum(w * np.prod(np.stack(fit), axis=0))),
                           tuple(float(np.sum(w * f)) for f in fit), tuple(float(np.sum(w * m)) for m in mean),
                           mu_mean, median, mu_var, mu_fit)


@dataclass(frozen=True)
class RegimeRule:
    """Approve when P(p_k ≥ p0 for every k | data) ≥ τ_A, reject when it is ≤ τ_R, looked at
    every ``look_every`` rollouts from N_min on (and at N_max); undecided at N_max."""

    p0: float = 0.95
    tau_accept: float = 0.95
    tau_reject: float = 0.05
    min_rollouts: int = 30
    max_rollouts: int = 300
    look_every: int = 1

    def __post_init__(self) -> None:
        for name in ("p0", "tau_accept", "tau_reject"):
            check_open_unit(name, getattr(self, name))
        if self.tau_reject >= self.tau_accept:
            raise InvalidInputError(expected(f"tau-reject < tau-accept = {self.tau_accept}", self.tau_reject))
        check_count("look every", self.look_every, minimum=1)
        if check_count("min rollouts", self.min_rollouts, minimum=1) > check_count("max rollouts", self.max_rollouts,
                                                                                    minimum=1):
            raise InvalidInputError(expected(f"min rollouts ≤ max rollouts = {self.max_rollouts}", self.min_rollouts))

    def looks_at(self, n: int) -> bool:
        return n == self.max_rollouts or (n >= self.min_rollouts and (n - self.min_rollouts) % self.look_every == 0)

    def decide(self, successes: Sequence[int], trials: Sequence[int]) -> tuple[Decision, RegimePosterior]:
        """The decision on the regimes' counts so far (``continue`` between looks)."""
        post = regime_posterior(successes, trials, self.p0)
        n = int(sum(trials))
        if n < self.min_rollouts or not self.looks_at(n):
            return Decision.CONTINUE, post
        if post.all_fit >= self.tau_accept:
            return Decision.APPROVE, post
        if post.all_fit <= self.tau_reject:
            return Decision.REJECT, post
        return Decision.CONTINUE, post

    def describe(self) -> dict[str, float | int | str]:
        return {"rule": "regimes", "p0": self.p0, "tau_accept": self.tau_accept, "tau_reject": self.tau_reject,
                "min_rollouts": self.min_rollouts, "max_rollouts": self.max_rollouts, "look_every": self.look_every,
                "kappa_range": f"log-uniform [{KAPPA_RANGE[0]:g}, {KAPPA_RANGE[1]:g}]"}
