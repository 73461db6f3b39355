"""The space a search explores: G's random parameters, in ζ units and in G's own quantiles.

A parameter G holds fixed (a number or a switch) stays at its value in every rollout of a
search; the others span G's support. ``to_conditions`` turns a row of searched values back
into a whole ζ, in the key order G samples in. ``from_unit`` maps the unit cube through G's
quantile functions, so u ~ U(0, 1)^d is exactly ζ ~ G (a Sobol' sequence or CMA-ES in the
cube explores G's support with G's own weighting, and never leaves it).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from clearance.conditions import ConditionDistribution
from clearance.conditions.distribution import Fixed, Marginal
from clearance.errors import ConfigError, expected


@dataclass(frozen=True)
class SearchSpace:
    distribution: ConditionDistribution
    names: tuple[str, ...]

    @classmethod
    def of(cls, g: ConditionDistribution) -> SearchSpace:
        from clearance.conditions import Mixture

        if isinstance(g, Mixture):  # its marginals are spans for range checks, not G's
            raise ConfigError(expected("a product distribution G to search (falsify, estimate, sensitivity)",
                                       f"the mixture {g.name!r} of {len(g.components)} scenarios: search one "
                                       "scenario's conditions"))
        names = tuple(k for k in sorted(g.marginals) if _random(g.marginals[k]))
        if not names:
            raise ConfigError(expected(f"a condition distribution with a random parameter to search ({g.name})",
                                       "every parameter fixed"))
        return cls(g, names)

    @property
    def dim(self) -> int:
        return len(self.names)

    def marginal(self, name: str) -> Marginal:
        return self.distribution.marginals[name]

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """(n, d) points of the unit cube → (n, d) searched values (G's quantiles)."""
        u = np.clip(np.asarray(u, dtype=float), 1e-12, 1 - 1e-12)  # normal tails stay finite
        return np.column_stack([self.marginal(k).ppf(u[:, j]) for j, k in enumerate(self.names)])

    def to_conditions(self, x: Sequence[float]) -> dict[str, Any]:
        """A whole ζ: the searched values ``x`` (in ``names`` order), the fixed ones as G holds them."""
        searched = dict(zip(self.names, (float(v) for v in x), strict=True))
        return {k: searched[k] if k in searched else _held(self.marginal(k))
                for k in sorted(self.distribution.marginals)}

    def values(self, conditions: Sequence[Mapping[str, Any]]) -> np.ndarray:
        """(n, d) searched values of recorded conditions."""
        return np.array([[float(c[k]) for k in self.names] for c in conditions], dtype=float).reshape(-1, self.dim)

    def log_density(self, x: np.ndarray) -> np.ndarray:
        """log g of the searched values (the fixed parameters' point masses contribute 0)."""
        x = np.asarray(x, dtype=float)
        with np.errstate(divide="ignore"):
            return np.sum([np.log(self.marginal(k).density(x[:, j])) for j, k in enumerate(self.names)], axis=0)

    def scale(self) -> tuple[np.ndarray, np.ndarray]:
        """Each parameter's centre and spread under G (median; half the central 68 % range):
        the units in which distances between conditions are compared."""
        q = np.array([[float(self.marginal(k).ppf(np.asarray(p))) for p in (0.16, 0.5, 0.84)] for k in self.names])
        spread = (q[:, 2] - q[:, 0]) / 2
        return q[:, 1], np.where(spread > 0, spread, 1.0)

    def mean_std(self) -> tuple[np.ndarray, np.ndarray]:
        """G's mean and standard deviation per parameter (the cross-entropy method's start)."""
        u = (np.arange(2048) + 0.5) / 2048  # a quantile grid: exact enough, and no random draw
        x = self.from_unit(np.tile(u[:, None], (1, self.dim)))
        return x.mean(axis=0), x.std(axis=0)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """G's support per parameter (±inf for a normal)."""
        s = [self.marginal(k).support() for k in self.names]
        return np.array([a for a, _ in s], dtype=float), np.array([b for _, b in s], dtype=float)


def _random(m: Marginal) -> bool:
    if isinstance(m, Fixed):
        return False
    lo, hi = m.support()
    return not (math.isfinite(lo) and lo == hi)


def _held(m: Marginal) -> Any:
    """The value of a parameter G does not vary (a switch stays a bool, as G samples it)."""
    return m.value if isinstance(m, Fixed) else float(m.support()[0])
