"""The regime a rollout belongs to: a bin of one condition parameter, or a mixture's component.

``--regimes PARAM:EDGES`` splits G by the bins of one parameter (``wind_power:4,8`` is three
regimes: below 4, from 4 to 8, 8 and above): a row's regime is a function of its recorded ζ.
``--regimes scenarios`` takes the components of a mixture G (``conditions/mixture.py``): a row's
regime is a function of its seed tree (the first uniform of its condition stream), so it is
re-derived from the master seed and the index, as its ζ is. Both read back from
:meth:`describe` (what a sequential regime campaign records with its rule).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from clearance.conditions import ConditionDistribution, Mixture
from clearance.conditions.binned import Binned
from clearance.errors import InvalidInputError, expected
from clearance.evidence.records import RolloutResult
from clearance.rollout.seeds import rollout_seeds

__all__ = ["COMPONENTS", "RegimeBins", "RegimeComponents", "RegimeSplit", "allocation_conditions", "parse_regimes"]

#: ``--regimes scenarios``: the regimes are the mixture's components.
COMPONENTS = "scenarios"


@dataclass(frozen=True)
class RegimeBins:
    parameter: str
    edges: tuple[float, ...]

    @classmethod
    def parse(cls, text: str) -> RegimeBins:
        """``PARAM:E1,E2,…`` with increasing finite edges."""
        name, sep, rest = str(text).partition(":")
        try:
            edges = tuple(float(e) for e in rest.split(",")) if rest.strip() else ()
        except ValueError:
            edges = ()
        if not sep or not name.strip() or not edges or not all(math.isfinite(e) for e in edges) \
                or any(b <= a for a, b in zip(edges, edges[1:])):
            raise InvalidInputError(expected("--regimes PARAM:EDGES (a condition parameter and increasing bin edges, "
                                             "e.g. wind_power:4,8)", text))
        return cls(name.strip(), edges)

    def describe(self) -> str:
        """``PARAM:EDGES`` as :meth:`parse` reads it back (exactly: each edge as its repr)."""
        return f"{self.parameter}:{','.join(repr(e) for e in self.edges)}"

    @property
    def labels(self) -> list[str]:
        e, p = self.edges, self.parameter
        return ([f"{p} < {e[0]:g}"] + [f"{a:g} ≤ {p} < {b:g}" for a, b in zip(e, e[1:])] + [f"{p} ≥ {e[-1]:g}"])

    def check_conditions(self, marginals: Any) -> None:
        """Refuse, before any rollout, a parameter the conditions do not draw."""
        names = sorted(getattr(marginals, "marginals", marginals) or ())
        if names and self.parameter not in names:
            raise InvalidInputError(expected(f"--regimes on a parameter of the conditions ({', '.join(names[:8])})",
                                             self.parameter))

    def of(self, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InvalidInputError(expected(f"a number for the regime parameter {self.parameter}", value))
        return sum(float(value) >= e for e in self.edges)

    def bound(self, conditions: Any = None, master_seed: int | None = None) -> RegimeBins:
        return self

    def index_of(self, row: RolloutResult) -> int:
        if self.parameter not in row.conditions:
            raise InvalidInputError(expected(f"a condition parameter {self.parameter} in the rollouts' ζ",
                                             f"ζ with {sorted(row.conditions)[:6]}"))
        return self.of(row.conditions[self.parameter])


@dataclass(frozen=True)
class RegimeComponents:
    """The components of a mixture G as the regimes: a row's is its seed tree's (``Mixture.component_of``)."""

    mixture: Mixture | None = None
    master_seed: int | None = None
    parameter: str = COMPONENTS

    @property
    def labels(self) -> list[str]:
        return list(self.mixture.labels) if self.mixture is not None else []

    def describe(self) -> str:
        return COMPONENTS

    def check_conditions(self, conditions: Any) -> None:
        if not isinstance(conditions, Mixture):
            raise InvalidInputError(expected("--regimes scenarios with conditions of [[scenario]] tables (a mixture)",
                                             f"the product distribution {getattr(conditions, 'name', conditions)!r}"))

    def bound(self, conditions: Any = None, master_seed: int | None = None) -> RegimeComponents:
        """With the campaign's mixture and master seed (what a row's component is derived from)."""
        if conditions is not None:
            self.check_conditions(conditions)
        return replace(self, mixture=conditions if conditions is not None else self.mixture,
                       master_seed=self.master_seed if master_seed is None else master_seed)

    def index_of(self, row: RolloutResult) -> int:
        if self.mixture is None or self.master_seed is None:
            raise InvalidInputError(expected("the campaign's mixture and master seed for --regimes scenarios",
                                             "regimes not bound to a campaign"))
        return self.mixture.component_at(row.index, rollout_seeds(self.master_seed, row.index).condition_rng)


def allocation_conditions(split: RegimeBins | RegimeComponents, conditions: ConditionDistribution
                          ) -> ConditionDistribution:
    """What a row allocated to a regime draws its ζ from (``RolloutTask.components``): a mixture's
    own components, or G seen through the bins of the split's parameter (``conditions.Binned``).
    The one rule for a campaign that allocates and for the audit and replay of its rows."""
    if isinstance(split, RegimeBins):
        return Binned.of(conditions, split.parameter, split.edges)
    if getattr(conditions, "cycle", False):
        raise InvalidInputError(expected("rows allocated to the components of a mixture drawn by its weights",
                                         "a suite run in turn (allocation = \"cycle\" already fixes each row's scenario)"))
    split.check_conditions(conditions)
    return conditions


def parse_regimes(text: str) -> RegimeBins | RegimeComponents:
    """``--regimes``: ``scenarios`` (a mixture's components) or ``PARAM:EDGES``."""
    return RegimeComponents() if str(text).strip() == COMPONENTS else RegimeBins.parse(text)


RegimeSplit = RegimeBins | RegimeComponents
