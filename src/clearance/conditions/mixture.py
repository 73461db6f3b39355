"""G as a mixture of named components: a scenario suite, or named regimes of G.

Validation engineers test against scenario libraries — a finite list of scenarios, each run
with fresh nuisance (seeds) — and name the regimes of their operating domain (``calm``,
``gusty``, ``storm``) with the share of operation each has. Both are one distribution: G is
the mixture Σ_k w_k G_k of its components, each a product distribution (a scenario is one whose
parameters are fixed). Rollout i draws its component with the first uniform of its condition
stream (by the weights), then its ζ from that component with the rest of the stream, so each
row is still a pure function of (the master seed, its index): audit re-derives its ζ and its
component as it does any row's, and the component of every row is in the seed tree.

A conditions TOML with ``[[scenario]]`` tables (instead of ``[conditions]``) is a mixture::

    name = "lander suite"
    base = "paper"              # the preset the components' other parameters come from
    [[scenario]]
    name = "calm"
    weight = 0.6                # its share of G (default: equal shares)
    conditions = { wind_power = 0.0, turbulence_power = 0.0 }
    [[scenario]]
    name = "storm"
    weight = 0.4
    conditions = { wind_power = { uniform = [15.0, 20.0] } }

``allocation = "cycle"`` (scenarios of equal shares only) runs the suite in turn instead —
rollout i in component i mod K, each scenario run the same number of times, as a scenario
library is run — still with ζ from the component and the rest of the row from the seed tree.
A scenario of such a suite may name its own reset seeds (``seeds = [11, 42, 97]``: a library's
cases, each a scenario run from a known seed): its j-th rollout (rollout i = j·K + k) resets with
``seeds[j mod len(seeds)]``; its sensor noise and the controller's randomness still come from the
seed tree, and the row records the seed it ran with (checked against the scenario's on every read).

Its ``marginals`` are each parameter's span over the components (for range checks, not G's
marginals: a search over G refuses a mixture).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from clearance.conditions.distribution import ConditionDistribution, Fixed, Marginal, Uniform
from clearance.errors import ConfigError, expected

#: The keys under which a recorded mixture keeps its components and its allocation (``describe()["parameters"]``).
MIXTURE_KEY = "__mixture__"
#: The most reset seeds one scenario may name.
MAX_SEEDS = 100_000
CYCLE_KEY = "__cycle__"
ALLOCATIONS = ("weights", "cycle")
#: A suite of more components than this is a sample, not a suite.
MAX_COMPONENTS = 10_000


def _span(marginals: Sequence[Marginal]) -> Marginal:
    """One parameter over the components: itself where they agree, else a Uniform over their supports."""
    first = marginals[0]
    if all(m.describe() == first.describe() for m in marginals):
        return first
    if any(isinstance(m, Fixed) and isinstance(m.value, bool) for m in marginals):
        return Uniform(0.0, 1.0)  # a switch set differently by the components
    lows, highs = zip(*(m.support() for m in marginals))
    return Uniform(float(min(lows)), float(max(highs)))


@dataclass(frozen=True)
class Mixture(ConditionDistribution):
    """Σ_k w_k G_k (see the module docstring). Build with :meth:`of`."""

    components: tuple[ConditionDistribution, ...] = ()
    weights: tuple[float, ...] = ()
    labels: tuple[str, ...] = field(default=())
    #: Rollout i in component i mod K (equal shares only), instead of a draw by the weights.
    cycle: bool = False
    #: Each component's own reset seeds, in turn (empty: from the seed tree); a suite run in turn only.
    seeds: tuple[tuple[int, ...], ...] = ()

    @classmethod
    def of(cls, name: str, components: Sequence[ConditionDistribution], weights: Sequence[float] | None = None,
           labels: Sequence[str] | None = None, base: str | None = None, resolved: bool = True,
           cycle: bool = False, seeds: Sequence[Sequence[int]] | None = None) -> Mixture:
        """``resolved``: the components are the domain's (every one sets every parameter); a file's
        components before resolution set only what they change."""
        if not components or len(components) > MAX_COMPONENTS:
            raise ConfigError(expected(f"1 to {MAX_COMPONENTS:,} scenarios", len(components)))
        labels = tuple(str(v) for v in (labels or [c.name for c in components]))
        if len(set(labels)) != len(labels):
            raise ConfigError(expected("scenario names that differ", sorted(labels)[:6]))
        raw = [1.0] * len(components) if weights is None else list(weights)
        if len(raw) != len(components) or not all(isinstance(w, (int, float)) and not isinstance(w, bool)
                                                  and math.isfinite(w) and w > 0 for w in raw):
            raise ConfigError(expected("a positive finite weight for every scenario", raw[:6]))
        total = math.fsum(raw)
        keys = sorted({k for c in components for k in c.marginals})
        missing = [(c.name, k) for c in components for k in keys if k not in c.marginals]
        if missing and resolved:
            raise ConfigError(expected("every scenario to set the same parameters (a base preset fills them)",
                                       f"{missing[0][1]} missing in {missing[0][0]!r}"))
        marginals = {k: _span([c.marginals[k] for c in components if k in c.marginals]) for k in keys}
        if cycle and max(raw) > min(raw) * (1 + 1e-12):
            raise ConfigError(expected("scenarios of equal weights with allocation = \"cycle\" (run in turn, unequal "
                                       "shares would not be G's)", sorted(set(raw))[:4]))
        return cls(name, marginals, base, tuple(components), tuple(w / total for w in raw), labels, bool(cycle),
                   _checked_seeds(seeds, labels, cycle))

    def component_of(self, rng: np.random.Generator) -> int:
        """The component of a rollout: its condition stream's first uniform, by the weights."""
        u = float(rng.uniform())
        edges = np.cumsum(self.weights)
        return min(int(np.searchsorted(edges, u, side="right")), len(self.components) - 1)

    def sample(self, rng: np.random.Generator) -> dict[str, Any]:
        return self.components[self.component_of(rng)].sample(rng)

    def component_at(self, index: int, rng: np.random.Generator) -> int:
        """Rollout ``index``'s component: in turn (``cycle``), else drawn by the weights from its stream."""
        return index % len(self.components) if self.cycle else self.component_of(rng)

    def sample_at(self, index: int, rng: np.random.Generator) -> dict[str, Any]:
        """Rollout ``index``'s ζ (what the engine draws): its component's, from the rest of its stream."""
        return self.components[self.component_at(index, rng)].sample(rng)

    def seed_at(self, index: int) -> int | None:
        """Rollout ``index``'s reset seed, where its scenario names seeds (None: the seed tree's)."""
        if not self.seeds:
            return None
        k, j = index % len(self.components), index // len(self.components)
        own = self.seeds[k]
        return own[j % len(own)] if own else None

    def sample_in(self, component: int, rng: np.random.Generator) -> dict[str, Any]:
        """ζ of a rollout allocated to ``component`` (a campaign allocating rollouts to regimes): the
        stream's first uniform is spent as a draw by the weights would spend it, so a rollout
        allocated to the component it would have drawn gets the same ζ."""
        if self.cycle or not 0 <= component < len(self.components):
            raise ConfigError(expected(f"a component in 0…{len(self.components) - 1} of a mixture drawn by its weights",
                                       component))
        rng.uniform()
        return self.components[component].sample(rng)

    def describe(self) -> dict[str, Any]:
        parts = [{"label": label, "weight": w, **c.describe(), **({"seeds": list(self.seeds[k])} if self.seeds and
                                                                  self.seeds[k] else {})}
                 for k, (label, w, c) in enumerate(zip(self.labels, self.weights, self.components))]
        return {"name": self.name, "parameters": {MIXTURE_KEY: parts, **({CYCLE_KEY: True} if self.cycle else {})}}

    def log_density(self, conditions: Mapping[str, np.ndarray]) -> np.ndarray:
        raise ConfigError(expected("a product distribution G for importance weights and searches",
                                   f"the mixture {self.name!r} (scenarios or regimes)"))

    def with_components(self, components: Sequence[ConditionDistribution]) -> Mixture:
        """The same mixture over other (resolved) components."""
        return Mixture.of(self.name, components, self.weights, self.labels, self.base, cycle=self.cycle,
                          seeds=self.seeds or None)


def _checked_seeds(seeds: Sequence[Sequence[int]] | None, labels: Sequence[str], cycle: bool
                   ) -> tuple[tuple[int, ...], ...]:
    """Each scenario's reset seeds: integers in [0, 2**32) (a Gymnasium reset seed, as the seed
    tree's are), only for a suite run in turn (a draw by the weights gives no scenario its j-th rollout)."""
    if seeds is None or not any(seeds):
        return ()
    if not cycle:
        raise ConfigError(expected('allocation = "cycle" for scenarios that name their seeds (each scenario\'s '
                                   "rollouts then take its seeds in turn)", "a suite drawn by its weights"))
    if len(seeds) != len(labels):
        raise ConfigError(expected(f"seeds for each of the {len(labels)} scenarios (or none)", len(seeds)))
    out = []
    for label, own in zip(labels, seeds):
        if not isinstance(own, (list, tuple)) or len(own) > MAX_SEEDS or not all(
                isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**32 for v in own):
            raise ConfigError(expected(f"seeds of {label!r}: a list of at most {MAX_SEEDS:,} integers in [0, 2**32)",
                                       repr(own)[:80]))
        out.append(tuple(int(v) for v in own))
    return tuple(out)
