"""The task that re-simulates recorded rows of a campaign (``clearance audit``, ``replay``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from clearance.conditions import ConditionDistribution, Fixed, parse_distribution
from clearance.domains.base import Domain
from clearance.errors import LedgerError, expected
from clearance.evidence.campaigns import REGIME_KEY, Campaign
from clearance.evidence.records import RolloutResult
from clearance.rollout.engine import RolloutTask
from clearance.rollout.seeds import nuisance_index
from clearance.safety import parse_spec


def recorded_task(campaign: Campaign, domain: Domain, controller: Any, rows: Sequence[RolloutResult],
                  batch_size: int = 16) -> RolloutTask:
    """The task that re-simulates ``rows`` of ``campaign``. A search campaign's conditions were
    chosen by its search, so its rows are re-run at their recorded ζ (checked to lie in G's
    support) with their recorded nuisance source; a validation campaign's ζ comes from the seed
    tree again, so a forged ζ shows as a mismatch."""
    conditions = parse_distribution(campaign.conditions["name"], campaign.conditions["parameters"])
    spec = parse_spec(campaign.spec["name"], campaign.spec["constraints"])
    task = RolloutTask(domain=domain, controller=controller, conditions=conditions, spec=spec,
                       master_seed=campaign.master_seed, batch_size=batch_size)
    if campaign.is_search:
        for r in rows:
            outside = _outside_support(conditions, r.conditions)
            if outside is not None:
                raise LedgerError(expected(f"search rows inside G's support (campaign {campaign.id})",
                                           f"row {r.index} with {outside}"))
        task.points = {r.index: r.conditions for r in rows}
        task.nuisance = {r.index: nuisance_index(r) for r in rows}
    stopping = campaign.regime_stopping
    if stopping is not None and stopping.allocated:
        # Each row's ζ came from the component it was allocated (audit checks the allocation itself).
        task.components = {r.index: k for r in rows if isinstance(k := r.extra.get(REGIME_KEY), int)
                           and not isinstance(k, bool) and 0 <= k < stopping.count}
    return task


def _outside_support(g: ConditionDistribution, zeta: dict[str, Any]) -> str | None:
    if sorted(zeta) != sorted(g.marginals):
        return f"parameters {sorted(zeta)}"
    for k, m in g.marginals.items():
        v = zeta[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            if not (isinstance(m, Fixed) and m.value == v):  # only a switch G holds fixed
                return f"{k} = {v!r}"
            continue
        lo, hi = m.support()
        if not lo <= float(v) <= hi:
            return f"{k} = {v!r} outside [{lo:g}, {hi:g}]"
    return None
