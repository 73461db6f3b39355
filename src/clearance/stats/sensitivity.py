"""Sobol' first and total indices from a Saltelli design, with bootstrap intervals (beyond the paper).

What drives failures: the share of the variance of an output (the safety margin, or the
failure indicator) that one operating-condition parameter explains alone (first index S_i)
and with all its interactions (total index S_Ti). The design has rows A_j, B_j and, for each
parameter i, AB_j^(i) = A_j with parameter i taken from B_j; the estimators are SciPy's
(``scipy.stats.sobol_indices``: Saltelli 2010 for S_i, Jansen for S_Ti). The intervals are
percentile bootstraps over design rows with an explicit generator (SciPy's own bootstrap of a
``SobolResult`` draws from fresh entropy, so it would not be reproducible).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected


@dataclass(frozen=True)
class SobolIndices:
    first: np.ndarray
    total: np.ndarray
    first_interval: np.ndarray  # (d, 2)
    total_interval: np.ndarray  # (d, 2)
    confidence: float
    base_samples: int
    #: The output's variance over the design: 0 means nothing varied, so no index means anything.
    variance: float


def _indices(f_a: np.ndarray, f_b: np.ndarray, f_ab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from scipy.stats import sobol_indices  # here, not at import: scipy.stats costs every CLI call ~0.45 s

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = sobol_indices(func={"f_A": f_a[None, :], "f_B": f_b[None, :], "f_AB": f_ab[:, None, :]}, n=f_a.size)
    return np.atleast_1d(res.first_order), np.atleast_1d(res.total_order)


def sobol_from_design(f_a: np.ndarray, f_b: np.ndarray, f_ab: np.ndarray, rng: np.random.Generator, *,
                      confidence: float = 0.95, resamples: int = 500) -> SobolIndices:
    """Indices of one output from its values on A (n,), B (n,) and the AB pages (d, n).

    >>> rng = np.random.default_rng(3); A, B = rng.uniform(size=(2, 2, 512))
    >>> AB = np.stack([np.where(np.arange(2)[:, None] == i, B, A) for i in range(2)])
    >>> f = lambda x: x[0] + 0.1 * x[1]
    >>> s = sobol_from_design(f(A), f(B), np.stack([f(p) for p in AB]), rng)
    >>> [round(float(v), 1) for v in s.total]
    [1.0, 0.0]
    """
    from scipy.stats import bootstrap  # here, not at import: scipy.stats costs every CLI call ~0.45 s

    f_a, f_b, f_ab = (np.asarray(v, dtype=float) for v in (f_a, f_b, f_ab))
    n = f_a.size
    if f_a.shape != (n,) or f_b.shape != (n,) or f_ab.ndim != 2 or f_ab.shape[1] != n or n < 8:
        raise InvalidInputError(expected("A and B values (n ≥ 8,) and AB values (d, n)", (f_a.shape, f_b.shape,
                                                                                          f_ab.shape)))
    if not 0 < confidence < 1:
        raise InvalidInputError(expected("a confidence level in (0, 1)", confidence))
    first, total = _indices(f_a, f_b, f_ab)
    variance = float(np.var(np.concatenate([f_a, f_b]), ddof=1))

    def statistic(idx: np.ndarray) -> np.ndarray:
        s, t = _indices(f_a[idx], f_b[idx], f_ab[:, idx])
        return np.concatenate([s, t])

    d = f_ab.shape[0]
    if variance == 0:
        zeros = np.zeros((d, 2))
        return SobolIndices(first, total, zeros, zeros, confidence, n, variance)
    res = bootstrap((np.arange(n),), statistic, n_resamples=resamples, confidence_level=confidence,
                    method="percentile", vectorized=False, rng=rng)
    lo, hi = np.asarray(res.confidence_interval.low), np.asarray(res.confidence_interval.high)
    both = np.stack([lo, hi], axis=1)
    return SobolIndices(first, total, both[:d], both[d:], confidence, n, variance)
