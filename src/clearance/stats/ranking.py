"""Ranking controllers from their evidence (beyond the paper).

Each controller i has an independent posterior Beta(a_i, b_i). The probability that i is
the best is P(p_i > p_j for all j ≠ i) = ∫ f_i(p) Π_{j≠i} F_j(p) dp, computed by
Gauss–Legendre quadrature on [0, 1] in log space (no Monte Carlo error).
"""

from __future__ import annotations

import numpy as np
from scipy import special, stats

from clearance.errors import InvalidInputError, expected


def probability_best(alpha: np.ndarray, beta: np.ndarray, nodes: int = 2000) -> np.ndarray:
    """P(controller i has the highest capability), shape (K,); sums to 1.

    >>> probability_best(np.array([1.0, 1.0]), np.array([1.0, 1.0])).round(6).tolist()
    [0.5, 0.5]
    """
    a = np.asarray(alpha, dtype=float)
    b = np.asarray(beta, dtype=float)
    if a.shape != b.shape or a.ndim != 1 or a.size == 0 or np.any(a <= 0) or np.any(b <= 0):
        raise InvalidInputError(expected("matching 1-D arrays of positive posterior parameters", (a.shape, b.shape)))
    if a.size == 1:
        return np.ones(1)
    # Nodes are concentrated where the posteriors live: split [0, 1] at their quantiles.
    edges = np.unique(np.concatenate([[0.0, 1.0], stats.beta.ppf([1e-9, 0.01, 0.5, 0.99, 1 - 1e-9], a[:, None],
                                                                b[:, None]).ravel()]))
    x, w = np.polynomial.legendre.leggauss(max(8, nodes // max(1, edges.size - 1)))
    pts, wts = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        if hi > lo:
            pts.append(lo + (x + 1) * (hi - lo) / 2)
            wts.append(w * (hi - lo) / 2)
    p = np.concatenate(pts)
    wt = np.concatenate(wts)
    logpdf = stats.beta.logpdf(p[None, :], a[:, None], b[:, None])
    logcdf = np.log(np.maximum(special.betainc(a[:, None], b[:, None], p[None, :]), 1e-300))
    total = logcdf.sum(axis=0)
    out = np.array([np.sum(wt * np.exp(logpdf[i] + total - logcdf[i])) for i in range(a.size)])
    return out / out.sum()
