"""Monitoring after approval: a Bernoulli CUSUM designed for its false-alarm rate (beyond the paper).

The paper places its approval before "runtime safety-monitoring"; this is that monitor. Field
episodes arrive one at a time, each safe or not, and the question is whether the capability
has dropped below what was approved. The monitor is Page's CUSUM on the log-likelihood ratio of
a degraded capability p1 against the approved one p_in (Page 1954; optimal for the worst-case
detection delay at a fixed false-alarm rate, Lorden 1971, Moustakides 1986):

    W_t = max(0, W_{t-1} + log f_{p1}(Y_t) / f_{p_in}(Y_t)),   alarm when W_t ≥ h.

Why a CUSUM and not a Bayesian monitor with the validation posterior as a discounted prior:
a CUSUM's two operating numbers — the average run length to a false alarm while the capability
is still p_in (ARL₀) and the expected delay once it is p1 — are properties of a finite Markov
chain, computed exactly here and designed for, as ``design`` does for the approval rule; a
discounted-prior monitor's false-alarm rate depends on the discount and drifts as evidence
accumulates. Its state is one integer, so it survives restarts.

Exactness: the two increments (log p1/p_in < 0 for a safe episode, log (1−p1)/(1−p_in) > 0 for
an unsafe one) are replaced by integers −d and +u in their ratio, so W lives on {0, 1, …, H−1}
and the chain is finite. The monitor runs exactly that integer chain, so the ARLs computed here
are those of the monitor that runs (no approximation of an approximation). Zero-state run
lengths are reported: for a CUSUM the worst case of Lorden's delay is the one from W = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_open_unit, check_positive_finite

__all__ = ["CusumDesign", "design_cusum", "run_length_moments"]

#: A design is refused when its chain would need more states than this (h too far from the drift).
MAX_STATES = 200_000
#: The largest run length the banded solve resolves (its conditioning grows with the ARL; beyond
#: ~10¹⁵ the solve's rounding is of the size of the answer). A larger ARL reads as ``inf``.
RESOLVED_ARL = 1e12
#: The largest ARL₀ a design may be asked for (a false alarm every 10⁹ episodes is none in practice).
MAX_REQUIRED_ARL = 1e9


def _resolved(arl: float) -> float:
    return arl if math.isfinite(arl) and 0.0 < arl <= RESOLVED_ARL else math.inf


@dataclass(frozen=True)
class CusumDesign:
    """A Bernoulli CUSUM on the integer lattice: a safe episode moves the statistic down by
    ``down`` (not below 0), an unsafe one up by ``up``; the alarm is at ``threshold`` or above."""

    #: The capability the monitor treats as fit (false alarms are counted at it).
    in_control: float
    #: The degraded capability it is tuned to detect.
    degraded: float
    down: int
    up: int
    threshold: int
    #: The required average run length to a false alarm at ``in_control``.
    required_arl: float

    def __post_init__(self) -> None:
        if min(self.down, self.up, self.threshold) < 1:
            raise InvalidInputError(expected("a CUSUM with steps and threshold ≥ 1",
                                             (self.down, self.up, self.threshold)))

    def step(self, state: int, safe: bool) -> int:
        """The statistic after one episode (an alarm when the result is ≥ ``threshold``)."""
        return max(state - self.down, 0) if safe else state + self.up

    def average_run_length(self, p: float, start: int = 0) -> float:
        """E[episodes until the alarm, the alarm's own included] when the capability is ``p``
        (``inf`` beyond ``RESOLVED_ARL``, where double precision no longer resolves the solve)."""
        return _resolved(float(run_length_moments(self, p)[0][start]))

    def run_length_sd(self, p: float, start: int = 0) -> float:
        mean, second = run_length_moments(self, p)
        if not math.isfinite(_resolved(float(mean[start]))):
            return math.inf
        return float(math.sqrt(max(second[start] - mean[start] ** 2, 0.0)))

    @property
    def arl_in_control(self) -> float:
        return self.average_run_length(self.in_control)

    @property
    def detection_delay(self) -> float:
        """Zero-state ARL at ``degraded``: the worst-case expected delay (Lorden) of a CUSUM."""
        return self.average_run_length(self.degraded)

    @property
    def threshold_llr(self) -> float:
        """h in log-likelihood-ratio units (one lattice step is |log p1/p_in| / down)."""
        return self.threshold * abs(math.log(self.degraded / self.in_control)) / self.down

    def describe(self) -> dict[str, float | int | str]:
        return {"monitor": "bernoulli-cusum", "in_control": self.in_control, "degraded": self.degraded,
                "down": self.down, "up": self.up, "threshold": self.threshold, "required_arl": self.required_arl}


def _transient_matrix(design: CusumDesign, p: float) -> np.ndarray:
    """I − Q in LAPACK band storage (Q: the chain's moves among the non-alarm states)."""
    d, u, h = design.down, design.up, design.threshold
    ab = np.zeros((d + u + 1, h))
    ab[u, :] = 1.0  # the diagonal
    states = np.arange(h)
    below = np.maximum(states - d, 0)
    # Band storage: entry (i, j) lives at ab[u + i - j, j].
    np.add.at(ab, (u + states - below, below), -p)
    up = states + u < h
    ab[0, states[up] + u] -= 1.0 - p  # entry (s, s + u)
    return ab


def run_length_moments(design: CusumDesign, p: float) -> tuple[np.ndarray, np.ndarray]:
    """E[T | W_0 = s] and E[T² | W_0 = s] for every state s, exactly (two banded solves).

    With Q the transient part of the chain: (I − Q) m = 1, and, since T = 1 + T' from the next
    state, E[T²] = 1 + 2 Q m + Q E[T²], so (I − Q) m₂ = 2 m − 1.
    """
    from scipy.linalg import solve_banded

    p = check_open_unit("the capability", p)
    ab = _transient_matrix(design, p)
    ones = np.ones(design.threshold)
    mean = solve_banded((design.down, design.up), ab, ones)
    second = solve_banded((design.down, design.up), ab, 2.0 * mean - 1.0)
    return mean, second


def _steps(in_control: float, degraded: float, resolution: float) -> tuple[int, int]:
    """The smallest integer steps (down, up) whose ratio is within ``resolution`` of the
    log-likelihood ratios' (the CUSUM tuned at ``degraded``)."""
    ratio = math.log((1.0 - degraded) / (1.0 - in_control)) / -math.log(degraded / in_control)
    for down in range(1, 1001):
        up = max(1, round(down * ratio))
        if abs(up / (down * ratio) - 1.0) <= resolution:
            return down, up
    return 1000, max(1, round(1000 * ratio))


def _smallest_threshold(in_control: float, degraded: float, down: int, up: int, required_arl: float) -> CusumDesign:
    """The smallest threshold whose ARL at ``in_control`` is ≥ ``required_arl`` (the ARL grows
    with the threshold, so a doubling search then bisection)."""
    def make(h: int) -> CusumDesign:
        return CusumDesign(in_control, degraded, down, up, h, required_arl)

    lo, hi = 1, max(up, 2)
    while make(hi).arl_in_control < required_arl:
        lo, hi = hi, 2 * hi
        if hi > MAX_STATES:
            raise InvalidInputError(expected(f"a false-alarm run length a chain of ≤ {MAX_STATES} states reaches",
                                             f"ARL₀ ≥ {required_arl:g} at p = {in_control:g} against {degraded:g}"))
    while lo < hi:
        mid = (lo + hi) // 2
        if make(mid).arl_in_control >= required_arl:
            hi = mid
        else:
            lo = mid + 1
    return make(lo)


def design_cusum(in_control: float, degraded: float, required_arl: float, *, resolution: float = 0.01
                 ) -> CusumDesign:
    """The CUSUM with ARL₀ ≥ ``required_arl`` at ``in_control`` and the smallest exact detection
    delay at ``degraded``: steps in the log-likelihood ratio's proportion (Page's tuning) and
    in a few proportions around it, each at its smallest admissible threshold.

    >>> d = design_cusum(0.95, 0.92, 1000)
    >>> d.arl_in_control >= 1000, d.detection_delay < d.arl_in_control
    (True, True)
    """
    in_control = check_open_unit("the in-control capability", in_control)
    degraded = check_open_unit("the degraded capability", degraded)
    if degraded >= in_control:
        raise InvalidInputError(expected(f"a degraded capability below the in-control {in_control:g}", degraded))
    required_arl = check_positive_finite("the required ARL to false alarm", required_arl)
    if not 1 <= required_arl <= MAX_REQUIRED_ARL:
        raise InvalidInputError(expected(f"a required ARL to false alarm of 1 … {MAX_REQUIRED_ARL:.0e} episodes",
                                         required_arl))
    down, up = _steps(in_control, degraded, resolution)
    best: CusumDesign | None = None
    for scale in (0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.4):
        tuned = max(1, round(up * scale))
        # Only a statistic that drifts down while the capability is in control can be tuned to any ARL₀.
        if (1 - in_control) * tuned - in_control * down >= 0:
            continue
        candidate = _smallest_threshold(in_control, degraded, down, tuned, required_arl)
        if best is None or candidate.detection_delay < best.detection_delay:
            best = candidate
    if best is None:  # Page's own tuning always drifts down in control; kept for a resolution that rounds badly
        raise InvalidInputError(expected("a CUSUM whose statistic drifts down in control", (down, up)))
    return best
