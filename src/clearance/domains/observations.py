"""The generic quantities of an episode's observations: what ``obs.I.STAT`` means in a spec.

One vocabulary for every domain built on a Gymnasium environment (``gym:ENV_ID`` and the
built-in ``cart-pole``), so a spec written for CartPole-v1 judges the same thing on either:
over the episode's *true* observations (before sensor noise), component by component, the
largest magnitude, the least and greatest value, the last value, and the same over the last
quarter of the episode (``tail_*``: a state held at the end, not merely reached).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: The statistics of each observation component, as ``obs.I.STAT`` names them.
STATISTICS = ("max_abs", "min", "max", "final", "tail_min", "tail_max", "tail_max_abs")


def observation_quantities(dim: int) -> list[str]:
    """The names ``obs.I.STAT`` for an observation of ``dim`` components."""
    return [f"obs.{i}.{s}" for i in range(dim) for s in STATISTICS]


def observation_statistics(states: Sequence[object] | np.ndarray) -> dict[str, float]:
    """``obs.I.STAT`` of an episode's true observations, the first (after reset) included."""
    true = np.asarray(states, dtype=np.float64).reshape(len(states), -1)
    peak, low, high, final = np.abs(true).max(axis=0), true.min(axis=0), true.max(axis=0), true[-1]
    tail = true[-max(1, len(true) // 4):]
    t_low, t_high, t_peak = tail.min(axis=0), tail.max(axis=0), np.abs(tail).max(axis=0)
    record: dict[str, float] = {}
    for i in range(true.shape[1]):
        record.update({f"obs.{i}.max_abs": float(peak[i]), f"obs.{i}.min": float(low[i]),
                       f"obs.{i}.max": float(high[i]), f"obs.{i}.final": float(final[i]),
                       f"obs.{i}.tail_min": float(t_low[i]), f"obs.{i}.tail_max": float(t_high[i]),
                       f"obs.{i}.tail_max_abs": float(t_peak[i])})
    return record


def observation_ranges(low: Sequence[float], high: Sequence[float]) -> dict[str, tuple[float, float]]:
    """The values each ``obs.I.STAT`` can take when observation I lies in [low_I, high_I]."""
    out: dict[str, tuple[float, float]] = {}
    for i, (lo, hi) in enumerate(zip(low, high)):
        lo, hi = float(lo), float(hi)
        least_abs = 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))
        for stat in ("min", "max", "final", "tail_min", "tail_max"):
            out[f"obs.{i}.{stat}"] = (lo, hi)
        for stat in ("max_abs", "tail_max_abs"):
            out[f"obs.{i}.{stat}"] = (least_abs, max(abs(lo), abs(hi)))
    return out
