"""Re-weighting rollouts to another operating-condition distribution (beyond the paper).

Rollouts drawn under G can estimate the capability under G' with importance weights
w_i = g'(ζ_i) / g(ζ_i) (self-normalized). The effective sample size
ESS = (Σ w)² / Σ w² says how much evidence is left; a G' that puts mass where G has none
cannot be estimated this way at all (the weights there are undefined), which is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected


@dataclass(frozen=True)
class ReweightedEstimate:
    estimate: float | None
    effective_sample_size: float
    n: int
    zero_weight_fraction: float
    warning: str | None


def importance_reweight(outcomes: np.ndarray, log_density_source: np.ndarray, log_density_target: np.ndarray,
                        min_ess: float = 100.0, uncovered: tuple[str, ...] = ()) -> ReweightedEstimate:
    """Self-normalized estimate of P(safe) under the target; all arrays shape (n,)."""
    y = np.asarray(outcomes, dtype=float)
    ls = np.asarray(log_density_source, dtype=float)
    lt = np.asarray(log_density_target, dtype=float)
    if not (y.shape == ls.shape == lt.shape) or y.ndim != 1:
        raise InvalidInputError(expected("outcomes and log densities of one shape (n,)", (y.shape, ls.shape, lt.shape)))
    if np.any(~np.isfinite(ls)):
        raise InvalidInputError(expected("rollouts inside the support of their own distribution", "log density −inf"))
    logw = lt - ls
    finite = np.isfinite(logw)
    if not finite.any():
        return ReweightedEstimate(None, 0.0, y.size, 1.0,
                                  "no rollout lies in the target's support: the target cannot be estimated")
    w = np.zeros_like(y)
    w[finite] = np.exp(logw[finite] - logw[finite].max())
    ess = float(w.sum() ** 2 / np.sum(w**2))
    # Rollouts outside the target's support get weight 0: that costs sample size (the ESS
    # shows it) but no bias. Target mass outside the *source's* support cannot be seen in the
    # samples at all; the caller checks the supports (``uncovered``).
    zero = float(np.mean(w == 0))
    warnings = []
    if ess < min_ess:
        warnings.append(f"effective sample size {ess:.1f} < {min_ess:g}: the re-weighted estimate is unreliable")
    if uncovered:
        warnings.append(f"the target puts mass where the rollouts never went ({', '.join(uncovered)}): "
                        "the estimate covers only the overlap")
    return ReweightedEstimate(float(np.sum(w * y) / w.sum()), ess, int(y.size), zero, "; ".join(warnings) or None)
