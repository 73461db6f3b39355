"""Ranking controllers from their evidence (beyond the paper).

Each controller i has an independent posterior Beta(a_i, b_i). The probability that i is
the best is P(p_i > p_j for all j ≠ i) = ∫ f_i(p) Π_{j≠i} F_j(p) dp. With β_i < 1 (a
prior β0 = 0.5 and no failures: the "perfect controller") f_i is unbounded at p = 1 and
quadrature in p loses digits there, so the integral is taken in u = F_i(p):

    P(best_i) = ∫_0^1 Π_{j≠i} F_j(F_i⁻¹(u)) du,

whose integrand is bounded by 1 and monotone. Composite Gauss–Legendre on subintervals
split where the other posteriors change fastest (their quantiles mapped through F_i) gives
the result to ~1e-12, checked against mpmath in the tests.
"""

from __future__ import annotations

import numpy as np
from scipy import special

from clearance.errors import InvalidInputError, expected

#: Quantiles of every posterior at which the u-axis is split.
_SPLIT_QUANTILES = np.array([1e-12, 1e-6, 1e-3, 0.01, 0.05, 0.2, 0.35, 0.5, 0.65, 0.8, 0.95, 0.99, 0.999,
                             1 - 1e-6, 1 - 1e-12])


def _inverse_cdf(a: float, b: float, u: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """F⁻¹(u), from the upper tail 1 − u where u is near 1 (``upper`` is 1 − u, exact)."""
    return np.where(u <= 0.5, special.betaincinv(a, b, u), special.betainccinv(a, b, upper))


def probability_best(alpha: np.ndarray, beta: np.ndarray, nodes: int = 48) -> np.ndarray:
    """P(controller i has the highest capability), shape (K,).

    Args:
        alpha, beta: shape (K,), the posterior parameters.
        nodes: Gauss–Legendre nodes per subinterval.

    Returns:
        P(p_i = max_j p_j) under independent Beta(α_i, β_i) posteriors, summing to 1.

    Raises:
        InvalidInputError: parameters that are not positive and finite, or shapes that differ.

    >>> probability_best(np.array([1.0, 1.0]), np.array([1.0, 1.0])).round(6).tolist()
    [0.5, 0.5]
    """
    a = np.asarray(alpha, dtype=float)
    b = np.asarray(beta, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0 or np.any(~np.isfinite(a)) or np.any(~np.isfinite(b)) \
            or np.any(a <= 0) or np.any(b <= 0):
        raise InvalidInputError(expected("matching 1-D arrays of positive posterior parameters", (a.shape, b.shape)))
    if a.size == 1:
        return np.ones(1)
    x, w = np.polynomial.legendre.leggauss(nodes)
    # Split points in p: every posterior's quantiles (lower and upper tails computed directly).
    split_p = np.concatenate([special.betaincinv(a[:, None], b[:, None], _SPLIT_QUANTILES[None, :7]).ravel(),
                              special.betainccinv(a[:, None], b[:, None], 1 - _SPLIT_QUANTILES[None, 7:]).ravel()])
    out = np.empty(a.size)
    for i in range(a.size):
        others = np.arange(a.size) != i
        # Each subinterval in u is kept as (lower, upper) pairs of u and of 1 − u, so the
        # upper tail keeps its digits near u = 1.
        u_edges = special.betainc(a[i], b[i], split_p)
        v_edges = special.betaincc(a[i], b[i], split_p)
        order = np.argsort(u_edges)
        u_edges = np.concatenate([[0.0], u_edges[order], [1.0]])
        v_edges = np.concatenate([[1.0], v_edges[order], [0.0]])
        total = 0.0
        for k in range(u_edges.size - 1):
            h = u_edges[k + 1] - u_edges[k]
            if not h > 0:
                continue
            t = (x + 1) / 2
            u = u_edges[k] + t * h
            v = v_edges[k] - t * (v_edges[k] - v_edges[k + 1])
            p = _inverse_cdf(a[i], b[i], u, v)
            integrand = np.prod(special.betainc(a[others, None], b[others, None], p[None, :]), axis=0)
            total += h / 2 * np.sum(w * integrand)
        out[i] = total
    return out
