"""``validate --regimes PARAM:EDGES``: approve only when the controller is fit in every regime of
G, not on average (``stats/hierarchical.py``: a hierarchical Beta–binomial model, exact on a grid).

The regimes are bins of one operating-condition parameter (``wind_power:4,8`` is three regimes:
wind below 4, from 4 to 8, 8 and above), or — ``--regimes scenarios`` — the components of a
mixture G (a conditions file of ``[[scenario]]`` tables: named regimes with their shares of G,
or a scenario suite; ``conditions/mixture.py``), each regime's rollouts drawn from its own
component. The campaign runs as it always does, its rollouts drawn from G; each used rollout
falls in the regime of its recorded ζ (bins) or of its seed tree (a component: the first
uniform of its condition stream), so the ledger's rows already say the regime of every row. The decision on the regimes uses the campaign rule's p0 and
thresholds: approve when P(p_k ≥ p0 for every regime k | evidence) ≥ τ_A, reject when it is
≤ τ_R, else continue (more rollouts: a regime is not yet settled). With regimes, the command's
exit code is this decision's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

from clearance.conditions import Mixture
from clearance.errors import InvalidInputError, expected
from clearance.evidence.records import RolloutResult
from clearance.rollout.seeds import rollout_seeds
from clearance.stats.hierarchical import RegimeRule, overdispersion
from clearance.stats.rules import BayesianRule, DecisionRule

__all__ = ["COMPONENTS", "RegimeBins", "RegimeComponents", "RegimeVerdict", "check_regime_rule", "parse_regimes",
           "regime_verdict"]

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


def parse_regimes(text: str) -> RegimeBins | RegimeComponents:
    """``--regimes``: ``scenarios`` (a mixture's components) or ``PARAM:EDGES``."""
    return RegimeComponents() if str(text).strip() == COMPONENTS else RegimeBins.parse(text)


@dataclass(frozen=True)
class RegimeVerdict:
    decision: str
    parameter: str
    labels: tuple[str, ...]
    successes: tuple[int, ...]
    trials: tuple[int, ...]
    #: Per regime: P(p_k ≥ p0 | evidence) and the partially pooled posterior mean of p_k.
    fit: tuple[float, ...]
    mean: tuple[float, ...]
    all_fit: float
    blocking: str
    pooled_mean: float
    #: The population of regimes (scenarios beyond a suite's): P(μ ≥ p0 | evidence), and the
    #: i.i.d. rollouts the evidence is worth about μ (below the rollouts used: overdispersion).
    population_fit: float = 0.0
    effective_rollouts: float = 0.0
    #: The χ² test of homogeneity's p-value (small: the regimes differ beyond binomial noise).
    homogeneity_p: float = 1.0

    def to_json(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def check_regime_rule(rule: DecisionRule) -> BayesianRule:
    """The rule regimes are judged by: a bayes rule (its p0, τ_A and τ_R)."""
    if not isinstance(rule, BayesianRule):
        raise InvalidInputError(expected("--regimes with a bayes rule (its τ_A and τ_R decide on the regimes)",
                                         f"a {rule.name} rule"))
    return rule


def regime_verdict(rows: Sequence[RolloutResult], trials: int, rule: DecisionRule,
                   bins: RegimeBins | RegimeComponents) -> RegimeVerdict:
    """The regimes' decision over the campaign's used rows (index < ``trials``)."""
    rule = check_regime_rule(rule)
    k = len(bins.labels)
    s, n = [0] * k, [0] * k
    for r in rows:
        if r.index >= trials:
            continue
        j = bins.index_of(r)
        n[j] += 1
        s[j] += int(r.safe)
    regime_rule = RegimeRule(rule.p0, rule.tau_accept, rule.tau_reject, min_rollouts=1, max_rollouts=max(sum(n), 1))
    decision, post = regime_rule.decide(s, n)
    labels = bins.labels
    spread = overdispersion(s, n)
    return RegimeVerdict(decision.value, bins.parameter, tuple(labels), tuple(s), tuple(n), post.fit, post.mean,
                         post.all_fit, labels[post.blocking], post.mu_mean, post.mu_fit, spread.effective_rollouts,
                         spread.p_value)
