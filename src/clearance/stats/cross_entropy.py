"""The cross-entropy method's update of a product of truncated normals (beyond the paper).

One stage (Rubinstein's multi-level cross-entropy method): from n rollouts drawn from the
current proposal, the level γ is the ρ-quantile of their safety margins (never below 0, the
failure threshold); the elites are the rollouts with margin ≤ γ; the next proposal's mean and
standard deviation per parameter are the elites' weighted mean and standard deviation
(weights w = g/q for estimation, all 1 for falsification), smoothed with the current ones;
there are at least ten elites, whatever the rarity.
A parameter whose elites are not shifted from the whole sample beyond sampling noise keeps
its current law: in many dimensions, fitting noise is what makes importance weights
degenerate (``shift_z = 0`` moves every parameter, as an optimizer does). A separate, smaller
smoothing of the standard deviations (Kroese, Porotsky and Rubinstein's dynamic smoothing)
keeps a noisy objective from collapsing the proposal before it has found anything.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected


@dataclass(frozen=True)
class CrossEntropyStage:
    """The next proposal's per-parameter (mean, std), the level reached and the elite count."""

    mean: np.ndarray
    std: np.ndarray
    level: float
    elites: int
    #: Which parameters moved this stage (the others kept their current law).
    moved: np.ndarray


def cross_entropy_update(x: np.ndarray, margins: np.ndarray, mean: np.ndarray, std: np.ndarray,
                         weights: np.ndarray | None = None, *, rarity: float = 0.1, smoothing: float = 0.7,
                         std_smoothing: float | None = None, min_std: np.ndarray | None = None,
                         shift_z: float = 2.0, min_elites: int = 10) -> CrossEntropyStage:
    """One cross-entropy stage. ``x``: (n, d) parameters of the rollouts; ``margins`` (n,);
    ``mean``/``std`` (d,) of the proposal they came from.

    >>> rng = np.random.default_rng(0)
    >>> x = rng.uniform(0, 1, (400, 2)); m = 0.8 - x[:, 0]          # fails where x0 > 0.8
    >>> s = cross_entropy_update(x, m, np.full(2, .5), np.full(2, .29))
    >>> bool(s.mean[0] > 0.7), bool(s.moved[0]), bool(s.moved[1])
    (True, True, False)
    """
    x = np.asarray(x, dtype=float)
    margins = np.asarray(margins, dtype=float)
    mean, std = np.asarray(mean, dtype=float), np.asarray(std, dtype=float)
    n, d = x.shape if x.ndim == 2 else (0, 0)
    if n < 2 or margins.shape != (n,) or mean.shape != (d,) or std.shape != (d,):
        raise InvalidInputError(expected("rollout parameters (n ≥ 2, d), margins (n,) and a (d,) proposal",
                                         (x.shape, margins.shape, mean.shape, std.shape)))
    beta = smoothing if std_smoothing is None else std_smoothing
    if not (0 < rarity < 1 and 0 < smoothing <= 1 and 0 <= beta <= 1):
        raise InvalidInputError(expected("0 < rarity < 1 and smoothings in (0, 1]", (rarity, smoothing, beta)))
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    # At least ``min_elites`` of them: a spread fitted to two or three points collapses the
    # proposal onto them (premature convergence), whatever the rarity says.
    level = max(float(np.quantile(margins, min(1.0, max(rarity, min_elites / n)))), 0.0)
    elite = margins <= level
    we = w[elite] / w[elite].sum()
    k = int(elite.sum())
    fit_mean = we @ x[elite]
    fit_std = np.sqrt(np.maximum(we @ (x[elite] - fit_mean) ** 2, 0.0))
    # The elites' mean, were they a plain subsample: its standard error is std/√k.
    spread = np.std(x, axis=0, ddof=1)
    moved = np.abs(fit_mean - np.mean(x, axis=0)) > shift_z * spread / math.sqrt(max(k, 1))
    moved &= k >= 2
    new_mean = np.where(moved, smoothing * fit_mean + (1 - smoothing) * mean, mean)
    new_std = np.where(moved, beta * fit_std + (1 - beta) * std, std)
    if min_std is not None:
        new_std = np.maximum(new_std, np.asarray(min_std, dtype=float))
    return CrossEntropyStage(new_mean, new_std, level, k, moved)
