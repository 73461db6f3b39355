"""The exponentially tilted uniform law on [−1, 1]: the proposal family of the sequential sampler.

A per-step disturbance u ~ U(−1, 1) (LunarLander's engine dispersion) is moved by drawing it
from q_θ(u) = e^{θu} / Z(θ) on the same support instead, Z(θ) = ∫ e^{θu} du = 2 sinh(θ)/θ. The
family is exponential with sufficient statistic u, so:

- the log-likelihood ratio of one draw is log q_θ(u)/p(u) = θu − A(θ) + log 2, A = log Z;
- a path whose steps fall in bins b, each bin with its own θ_b, has the log ratio
  Σ_b θ_b S_b − n_b (A(θ_b) − log 2) — a function of each bin's count n_b and sum S_b alone, so
  a recorded row's ratio under *any* tilt is computable from those two numbers per bin;
- the cross-entropy update of θ_b (weighted maximum likelihood over the elite paths) solves
  A'(θ_b) = Σ w S_b / Σ w n_b: the tilted mean equals the elite's weighted mean draw.

A rollout is drawn from the defensive mixture λ·P + (1 − λ)·Q of the whole path laws, so its
importance weight is 1/(λ + (1 − λ)·e^{L}) ≤ 1/λ whatever the path's ratio L — the weights stay
bounded over hundreds of steps, and the estimator stays unbiased (Hesterberg's defensive
importance sampling, applied to path measures).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

LOG2 = math.log(2.0)
#: Below this |θ| the series forms are used (the closed forms lose digits to cancellation).
_SMALL = 1e-4


def log_partition(theta: float) -> float:
    """A(θ) = log ∫_{−1}^{1} e^{θu} du = log(2 sinh θ / θ), with A(0) = log 2."""
    a = abs(theta)
    if a < _SMALL:
        return LOG2 + theta * theta / 6.0
    return a + math.log1p(-math.exp(-2.0 * a)) - math.log(a)


def mean(theta: float) -> float:
    """E_θ[u] = A'(θ) = coth θ − 1/θ (odd, increasing, in (−1, 1))."""
    if abs(theta) < _SMALL:
        return theta / 3.0 - theta ** 3 / 45.0
    return 1.0 / math.tanh(theta) - 1.0 / theta


def variance(theta: float) -> float:
    """Var_θ[u] = A''(θ) = 1/θ² − 1/sinh² θ (1/3 at θ = 0)."""
    if abs(theta) < 1e-2:
        return 1.0 / 3.0 - theta * theta / 15.0
    return 1.0 / theta ** 2 - 1.0 / math.sinh(theta) ** 2


def sample(theta: float, v: float) -> float:
    """The draw of q_θ whose CDF is ``v`` ∈ [0, 1) (inverse transform, stable for any θ)."""
    if abs(theta) < 1e-12:
        return 2.0 * v - 1.0
    if theta > 0:  # e^{θ(u−1)} = v + (1 − v) e^{−2θ} = 1 + (1 − v)(e^{−2θ} − 1): log1p keeps tiny θ exact
        u = 1.0 + math.log1p((1.0 - v) * math.expm1(-2.0 * theta)) / theta
    else:
        u = -1.0 + math.log1p(v * math.expm1(2.0 * theta)) / theta
    return min(1.0, max(-1.0, u))  # at the support's ends the division can round a last bit outside it


def log_ratio(theta: float, u: float) -> float:
    """log q_θ(u) / p(u) for one draw, p the uniform density 1/2."""
    return theta * u - log_partition(theta) + LOG2


def path_log_ratio(counts: Sequence[float], sums: Sequence[float], thetas: Sequence[float]) -> float:
    """log Q/P of a path from its per-bin draw counts and sums under per-bin tilts ``thetas``."""
    return float(sum(t * s - n * (log_partition(t) - LOG2) for n, s, t in zip(counts, sums, thetas, strict=True)
                     if n))


def solve_mean(target: float, limit: float) -> float:
    """θ with E_θ[u] = ``target``, clipped to [−limit, limit] (the cross-entropy update of one bin)."""
    if not math.isfinite(target) or abs(target) < 1e-15:
        return 0.0
    hi = limit
    if abs(target) >= abs(mean(math.copysign(hi, target))):
        return math.copysign(hi, target)
    lo_t, hi_t = 0.0, math.copysign(hi, target)
    for _ in range(80):  # bisection: A' is monotone, 80 halvings reach double precision
        mid = 0.5 * (lo_t + hi_t)
        if (mean(mid) < target) == (target > 0):
            lo_t = mid
        else:
            hi_t = mid
    return 0.5 * (lo_t + hi_t)


def defensive_log_weight(path_ratio: float, share: float) -> float:
    """log of the importance weight 1/(λ + (1 − λ) e^{L}) of a path drawn from λ·P + (1 − λ)·Q,
    L = log Q/P its path ratio, λ = ``share`` (every weight is at most 1/λ)."""
    return -float(np.logaddexp(math.log(share), math.log1p(-share) + path_ratio))


def cross_entropy_tilts(counts: np.ndarray, sums: np.ndarray, weights: np.ndarray, *, prior: float, limit: float,
                        previous: np.ndarray | None = None, smoothing: float = 1.0) -> np.ndarray:
    """The cross-entropy update of per-bin tilts from weighted elite paths.

    ``counts`` and ``sums`` have shape (paths, draws per step, bins); ``weights`` (paths,) are the
    elite paths' importance weights (0 for the others). Each bin's tilt solves
    A'(θ) = Σ w S / (Σ w n + ``prior``): weighted maximum likelihood, shrunk to the untilted law by
    ``prior`` pseudo-draws of mean 0 (a bin the elite barely visits stays near 0); then blended with
    ``previous`` by ``smoothing`` (the usual smoothed CE step), and clipped to ±``limit``.
    """
    w = np.asarray(weights, dtype=float)
    if w.sum() > 0:  # in units of elite paths, so that ``prior`` means the same at any weight scale
        w = w * ((w > 0).sum() / w.sum())
    w = w[:, None, None]
    n = (w * counts).sum(axis=0)
    s = (w * sums).sum(axis=0)
    target = s / (n + prior)
    fitted = np.vectorize(lambda m: solve_mean(float(m), limit))(target) if target.size else target
    if previous is not None:
        fitted = smoothing * fitted + (1.0 - smoothing) * previous
    return np.clip(fitted, -limit, limit)
