"""The generic quantities of an episode's observations: what ``obs.I.STAT`` means in a spec.

One vocabulary for every domain built on a Gymnasium environment (``gym:ENV_ID`` and the
built-in ``cart-pole``), so a spec written for CartPole-v1 judges the same thing on either:
over the episode's *true* observations (before sensor noise), component by component, the
largest magnitude, the least and greatest value, the last value, and the same over the last
quarter of the episode (``tail_*``: a state held at the end, not merely reached).

A ``Dict`` observation (goal-conditioned agents: ``observation``, ``achieved_goal``,
``desired_goal``) is flattened key by key in its space's order — the order SB3's
``CombinedExtractor`` concatenates them in — and its components are named by key:
``obs.desired_goal.0.final``. The order and sizes are its :data:`Layout`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: The statistics of each observation component, as ``obs.I.STAT`` names them.
STATISTICS = ("max_abs", "min", "max", "final", "tail_min", "tail_max", "tail_max_abs")

#: A Dict observation's keys and sizes, in the order its components are flattened.
Layout = tuple[tuple[str, int], ...]


def component_names(dim: int, layout: Layout | None = None) -> list[str]:
    """What ``obs.NAME.STAT`` calls each flattened component: ``I`` for a vector,
    ``KEY.I`` for a Dict observation."""
    if layout is None:
        return [str(i) for i in range(dim)]
    return [f"{key}.{i}" for key, size in layout for i in range(size)]


def flatten_dict(obs: object, layout: Layout, dtype: type = np.float64) -> np.ndarray:
    """A Dict observation as one vector, key by key in ``layout``'s order (not the order the
    environment happened to build its dict in: highway-env's parking returns ``observation``
    first, its space sorts it last)."""
    if not isinstance(obs, dict):
        raise TypeError(f"a dict observation, got {type(obs).__name__}")
    return np.concatenate([np.asarray(obs[key], dtype=dtype).reshape(-1) for key, _ in layout])


def observation_quantities(dim: int, layout: Layout | None = None) -> list[str]:
    """The names ``obs.I.STAT`` (``obs.KEY.I.STAT``) for an observation of ``dim`` components."""
    return [f"obs.{c}.{s}" for c in component_names(dim, layout) for s in STATISTICS]


def observation_statistics(states: Sequence[object] | np.ndarray, layout: Layout | None = None) -> dict[str, float]:
    """``obs.I.STAT`` of an episode's true observations, the first (after reset) included
    (flattened vectors; ``layout`` names a Dict observation's components)."""
    true = np.asarray(states, dtype=np.float64).reshape(len(states), -1)
    peak, low, high, final = np.abs(true).max(axis=0), true.min(axis=0), true.max(axis=0), true[-1]
    tail = true[-max(1, len(true) // 4):]
    t_low, t_high, t_peak = tail.min(axis=0), tail.max(axis=0), np.abs(tail).max(axis=0)
    record: dict[str, float] = {}
    for i, c in enumerate(component_names(true.shape[1], layout)):
        record.update({f"obs.{c}.max_abs": float(peak[i]), f"obs.{c}.min": float(low[i]),
                       f"obs.{c}.max": float(high[i]), f"obs.{c}.final": float(final[i]),
                       f"obs.{c}.tail_min": float(t_low[i]), f"obs.{c}.tail_max": float(t_high[i]),
                       f"obs.{c}.tail_max_abs": float(t_peak[i])})
    return record


def observation_ranges(low: Sequence[float], high: Sequence[float],
                       layout: Layout | None = None) -> dict[str, tuple[float, float]]:
    """The values each ``obs.I.STAT`` can take when observation I lies in [low_I, high_I]."""
    out: dict[str, tuple[float, float]] = {}
    for c, lo, hi in zip(component_names(len(low), layout), low, high):
        lo, hi = float(lo), float(hi)
        least_abs = 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))
        for stat in ("min", "max", "final", "tail_min", "tail_max"):
            out[f"obs.{c}.{stat}"] = (lo, hi)
        for stat in ("max_abs", "tail_max_abs"):
            out[f"obs.{c}.{stat}"] = (least_abs, max(abs(lo), abs(hi)))
    return out
