"""G seen through the bins of one of its parameters: each bin's own sub-distribution.

A campaign that allocates its rows to the regimes ``PARAM:EDGES`` least settled (issue 36) draws
a row allocated to bin k from G(· | PARAM ∈ bin k): every other parameter as G draws it, the
binned one by inverse transform of its marginal truncated to the bin,

    ζ_PARAM = F⁻¹(F(e_{k−1}) + U · (F(e_k) − F(e_{k−1}))),   U ~ U[0, 1) from the row's condition stream,

with F the marginal's distribution function (found from its quantile function by bisection, so
every marginal that has a quantile function has it). The bin of a draw is the one it was
allocated, rounding included: a value rounded onto the bin's upper edge is moved one ulp below it.
The ledger records G itself (``describe``); the bins come back from the campaign's recorded
regimes, so ``audit`` and ``replay`` rebuild this view and re-simulate each row in its bin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from clearance.conditions.distribution import ConditionDistribution, Marginal
from clearance.conditions.mixture import Mixture
from clearance.errors import ConfigError, expected

__all__ = ["Binned"]

#: Bisection steps of the distribution function: 2⁻⁶⁰ in u, below a double's resolution near 1.
_STEPS = 60


def distribution_function(marginal: Marginal, x: float) -> float:
    """F(x) = P(ζ < x) for a marginal known by its (non-decreasing) quantile function: the largest
    u with F⁻¹(u) < x (0 where none is, 1 where every u is)."""
    if not float(marginal.ppf(np.array([0.0]))[0]) < x:
        return 0.0
    if float(marginal.ppf(np.array([1.0]))[0]) < x:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(_STEPS):
        mid = 0.5 * (lo + hi)
        if float(marginal.ppf(np.array([mid]))[0]) < x:
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class Binned(ConditionDistribution):
    """G (a product distribution) with its rows drawable from the bin of ``parameter`` they are
    allocated to (``sample_in``); drawn otherwise, and described, exactly as G."""

    parameter: str = ""
    edges: tuple[float, ...] = ()
    #: (F(e_{k−1}), F(e_k)) for each bin k, computed once by ``of``.
    bounds: tuple[tuple[float, float], ...] = ()

    @classmethod
    def of(cls, g: ConditionDistribution, parameter: str, edges: tuple[float, ...]) -> Binned:
        """The view of ``g`` by the bins of ``parameter``; refused for a mixture (its parameter's
        law is its components', one regime split at a time) or a bin G never draws from."""
        if isinstance(g, Mixture):
            raise ConfigError(expected("rows allocated to bins of a parameter of a product distribution G",
                                       f"the mixture {g.name!r} (allocate over its components: --regimes scenarios)"))
        if parameter not in g.marginals:
            raise ConfigError(expected(f"a parameter of G for the regimes ({', '.join(sorted(g.marginals)[:8])})",
                                       parameter))
        marginal = g.marginals[parameter]
        cuts = [0.0, *(distribution_function(marginal, float(e)) for e in edges), 1.0]
        view = cls(g.name, g.marginals, g.base, parameter, tuple(float(e) for e in edges), tuple(zip(cuts, cuts[1:])))
        empty = [k for k, (lo, hi) in enumerate(view.bounds) if not hi > lo]
        if empty:
            raise ConfigError(expected(f"every regime of {parameter} drawn by G with positive probability "
                                       "(a regime G never reaches cannot be given rows from it)",
                                       f"regime {empty[0]} with probability 0 under {g.marginals[parameter].describe()}"))
        return view

    def sample_in(self, component: int, rng: np.random.Generator) -> dict[str, Any]:
        """ζ of a row allocated to bin ``component``: G's draw with the binned parameter from the bin."""
        if isinstance(component, bool) or not 0 <= component < len(self.bounds):
            raise ConfigError(expected(f"a regime in 0…{len(self.bounds) - 1} of {self.parameter}", component))
        lo, hi = self.bounds[component]
        zeta: dict[str, Any] = {}
        for name in sorted(self.marginals):  # G's order, so each other parameter draws as it would
            if name != self.parameter:
                zeta[name] = self.marginals[name].sample(rng)
                continue
            value = float(self.marginals[name].ppf(np.array([lo + float(rng.uniform()) * (hi - lo)]))[0])
            floor = self.edges[component - 1] if component > 0 else -math.inf
            ceiling = self.edges[component] if component < len(self.edges) else math.inf
            zeta[name] = min(max(value, floor), math.nextafter(ceiling, -math.inf))
        return zeta

    def describe(self) -> dict[str, Any]:
        return ConditionDistribution(self.name, self.marginals, self.base).describe()
