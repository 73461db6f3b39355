"""Conditional capability p(ζ): the posterior safe rate within bins of one parameter."""

from __future__ import annotations

import numpy as np

from clearance.stats.posterior import BetaPrior


def binned_capability(values: np.ndarray, outcomes: np.ndarray, bins: int, p0: float,
                      prior: BetaPrior | None = None, level: float = 0.95) -> list[dict[str, float]]:
    """Equal-width bins of ``values`` (shape (n,)): n, S, posterior mean, credible interval, q."""
    prior = prior or BetaPrior()
    v = np.asarray(values, dtype=float)
    y = np.asarray(outcomes, dtype=bool)
    lo, hi = float(np.min(v)), float(np.max(v))
    edges = np.linspace(lo, hi, bins + 1) if hi > lo else np.array([lo, lo])
    which = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, len(edges) - 2)
    rows = []
    for k in range(len(edges) - 1):
        mask = which == k
        n, s = int(mask.sum()), int(y[mask].sum())
        post = prior.update(s, n)
        ci = post.credible_interval(level)
        rows.append({"lo": float(edges[k]), "hi": float(edges[k + 1]), "n": n, "successes": s, "mean": post.mean,
                     "ci_lo": ci[0], "ci_hi": ci[1], "approval_probability": post.approval_probability(p0)})
    return rows
