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

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

from clearance.evidence.campaigns import REGIME_KEY
from clearance.evidence.records import RolloutResult
from clearance.rollout.regimes import COMPONENTS, RegimeBins, RegimeComponents, parse_regimes
from clearance.stats.hierarchical import RegimeRule, overdispersion
from clearance.stats.regime_sequential import regime_bayes_rule
from clearance.stats.rules import DecisionRule

__all__ = ["COMPONENTS", "RegimeBins", "RegimeComponents", "RegimeVerdict", "parse_regimes",
           "regime_verdict"]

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


def regime_verdict(rows: Sequence[RolloutResult], trials: int, rule: DecisionRule,
                   bins: RegimeBins | RegimeComponents) -> RegimeVerdict:
    """The regimes' decision over the campaign's used rows (index < ``trials``)."""
    rule = regime_bayes_rule(rule)
    k = len(bins.labels)
    s, n = [0] * k, [0] * k
    for r in rows:
        if r.index >= trials:
            continue
        # A campaign that stopped on regimes recorded each row's (allocated rows: not G's draw);
        # audit checks it against the ζ, the seed tree or the allocation.
        j = r.extra[REGIME_KEY] if REGIME_KEY in r.extra else bins.index_of(r)
        n[j] += 1
        s[j] += int(r.safe)
    regime_rule = RegimeRule(rule.p0, rule.tau_accept, rule.tau_reject, min_rollouts=1, max_rollouts=max(sum(n), 1))
    decision, post = regime_rule.decide(s, n)
    labels = bins.labels
    spread = overdispersion(s, n)
    return RegimeVerdict(decision.value, bins.parameter, tuple(labels), tuple(s), tuple(n), post.fit, post.mean,
                         post.all_fit, labels[post.blocking], post.mu_mean, post.mu_fit, spread.effective_rollouts,
                         spread.p_value)
