"""Simulated and real trials together: the capability on the real system, p_real, with the
simulator's evidence discounted by how well it agrees with the real trials (beyond the paper,
which names sim-to-real uncertainty as future work).

Model: a normalized power prior (Ibrahim & Chen 2000; Duan, Ye & Smith 2006). The simulated
evidence (S_s of n_s) enters raised to a power a ∈ [0, 1]:

    π(p_real | a) = Beta(α0 + a·S_s, β0 + a·F_s),      a ~ Beta(c, d)  (default uniform),

and the real outcomes (S_r of n_r) are Binomial(n_r, p_real). Given a, their marginal
likelihood is Beta-binomial, so the posterior of a is one-dimensional and exact up to
quadrature:

    π(a | data) ∝ π(a) · B(α0 + a S_s + S_r, β0 + a F_s + F_r) / B(α0 + a S_s, β0 + a F_s),

and q_real = P(p_real ≥ p0 | data) = ∫ π(a | data) · P(Beta(α0 + aS_s + S_r, β0 + aF_s + F_r) ≥ p0) da.

Why this and not p_real = p_sim − Δ with a prior on Δ: the discount is *learned from agreement*
(real trials that look like the simulator give a near 1, real failures the simulator never
shows push a toward 0), and it needs no scale for Δ that a user would have to invent. With no
real trials, π(a | data) = π(a): the simulator's evidence counts only as much as the prior on a
says it transfers — by default, half on average — which is the honest answer to "is it fit on
the real system?" before any real trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_counts, check_open_unit, check_positive_finite
from clearance.stats.posterior import BetaPrior

__all__ = ["SimToReal", "check_discount_prior", "sim_to_real"]

#: Gauss–Jacobi nodes over a ∈ [0, 1] (checked against adaptive quadrature to 1e-8 and better).
NODES = 256
#: The largest discount-prior parameter (Beta(100, 1) already says a ≈ 0.99; beyond it Gauss–Jacobi weights overflow).
MAX_DISCOUNT_WEIGHT = 100.0


@dataclass(frozen=True)
class SimToReal:
    #: P(p_real ≥ p0 | simulated and real outcomes) and its complement.
    approval_probability: float
    false_approval_risk: float
    #: Posterior mean of the discount a (1: the simulator transfers; 0: it tells nothing).
    discount_mean: float
    #: Posterior mean of p_real.
    posterior_mean: float
    #: The simulated evidence worth as many real rollouts, on average under π(a | data): E[a]·n_s.
    effective_sim_trials: float


def _log_beta(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.asarray(special.betaln(a, b), dtype=float)


def check_discount_prior(discount_prior: tuple[float, float]) -> tuple[float, float]:
    """(c, d) of the Beta prior on the discount, each in (0, 100]."""
    if not isinstance(discount_prior, (tuple, list)) or len(discount_prior) != 2:
        raise InvalidInputError(expected("a discount prior (c, d)", discount_prior))
    c = check_positive_finite("the discount prior's first parameter", discount_prior[0])
    d = check_positive_finite("the discount prior's second parameter", discount_prior[1])
    if max(c, d) > MAX_DISCOUNT_WEIGHT:
        raise InvalidInputError(expected(f"discount prior parameters ≤ {MAX_DISCOUNT_WEIGHT:g}", tuple(discount_prior)))
    return c, d


def sim_to_real(sim_successes: int, sim_trials: int, real_successes: int, real_trials: int, p0: float, *,
                prior: BetaPrior | None = None, discount_prior: tuple[float, float] = (1.0, 1.0)) -> SimToReal:
    """q_real under the normalized power prior (module docstring).

    >>> r = sim_to_real(100, 100, 10, 10, 0.95)
    >>> round(r.approval_probability, 3) > round(sim_to_real(100, 100, 0, 0, 0.95).approval_probability, 3)
    True
    """
    s_s, n_s = check_counts(sim_successes, sim_trials)
    s_r, n_r = check_counts(real_successes, real_trials)
    p0 = check_open_unit("p0", p0)
    prior = prior or BetaPrior()
    c, d = check_discount_prior(discount_prior)
    # Gauss–Jacobi: the prior's a^(c−1) (1−a)^(d−1) is the rule's weight, integrated exactly
    # (endpoint singularities of c, d < 1 included); the rest of the integrand is smooth in a.
    x, w = special.roots_jacobi(NODES, d - 1.0, c - 1.0)
    a = 0.5 * (x + 1.0)
    alpha0, beta0 = prior.alpha + a * s_s, prior.beta + a * (n_s - s_s)
    alpha1, beta1 = alpha0 + s_r, beta0 + (n_r - s_r)
    # The log marginal likelihood of the real outcomes given a (its binomial factor cancels).
    log_post = _log_beta(alpha1, beta1) - _log_beta(alpha0, beta0)
    weights = w * np.exp(log_post - log_post.max())
    weights /= weights.sum()
    # Weights summing to 1 within rounding: a probability of 1 + 2e-16 is read as 1.
    q = min(1.0, max(0.0, float(np.sum(weights * special.betaincc(alpha1, beta1, p0)))))
    risk = min(1.0, max(0.0, float(np.sum(weights * special.betainc(alpha1, beta1, p0)))))
    mean = float(np.sum(weights * alpha1 / (alpha1 + beta1)))
    discount = float(np.sum(weights * a))
    return SimToReal(q, risk, discount, mean, discount * n_s)
