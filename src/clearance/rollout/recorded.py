"""The task that re-simulates recorded rows of a campaign (``clearance audit``, ``replay``)."""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

from clearance.conditions import ConditionDistribution, Fixed, parse_distribution
from clearance.domains.base import Domain
from clearance.domains.nuisance import NUISANCE_KEY, Steering, TiltProposal, nuisance_bins_of, steered_log_weight
from clearance.errors import DomainError, InvalidInputError, LedgerError, expected
from clearance.evidence.campaigns import REGIME_KEY, Campaign
from clearance.evidence.records import RolloutResult
from clearance.rollout.engine import RolloutTask
from clearance.rollout.regimes import allocation_conditions, parse_regimes
from clearance.rollout.seeds import nuisance_index
from clearance.safety import parse_spec


def recorded_task(campaign: Campaign, domain: Domain, controller: Any, rows: Sequence[RolloutResult],
                  batch_size: int = 16) -> RolloutTask:
    """The task that re-simulates ``rows`` of ``campaign``. A search campaign's conditions were
    chosen by its search, so its rows are re-run at their recorded ζ (checked to lie in G's
    support) with their recorded nuisance source; a validation campaign's ζ comes from the seed
    tree again, so a forged ζ shows as a mismatch."""
    conditions = recorded_conditions(campaign)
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
        steering = {r.index: st for r in rows if (st := steering_of(r, domain, campaign.id)) is not None}
        task.steering = steering or None
    stopping = campaign.regime_stopping
    if stopping is not None and stopping.allocated:
        # Each row's ζ came from the regime it was allocated (audit checks the allocation itself).
        task.conditions = allocation_conditions(parse_regimes(stopping.split), conditions)
        task.components = {r.index: k for r in rows if isinstance(k := r.extra.get(REGIME_KEY), int)
                           and not isinstance(k, bool) and 0 <= k < stopping.count}
    return task


def recorded_conditions(campaign: Campaign) -> ConditionDistribution:
    """G as the campaign recorded it (a scenario suite with the seeds it names, if any)."""
    return parse_distribution(campaign.conditions["name"], campaign.conditions["parameters"])


def steering_of(row: RolloutResult, domain: Domain, campaign_id: int) -> Steering | None:
    """How a sequential sampler's row drew its per-step nuisance (None: a row nobody steered), read
    back from its search record and checked against the domain's bins."""
    search = (row.extra or {}).get("search") or {}
    if "proposal" not in search:
        return None
    bins = nuisance_bins_of(domain)
    if bins is None:
        raise LedgerError(expected(f"steered rows only on a domain with a movable nuisance (campaign {campaign_id})",
                                   f"row {row.index} on {getattr(domain, 'name', '?')}"))
    try:
        proposal = TiltProposal.from_json(search["proposal"], bins)
    except InvalidInputError as exc:
        raise LedgerError(f"row {row.index} of campaign {campaign_id}: {exc}") from None
    if search.get("drawn_from") not in ("proposal", "G"):
        raise LedgerError(expected(f"a steered row drawn from the proposal or from G (campaign {campaign_id})",
                                   f"row {row.index} drawn from {search.get('drawn_from')!r}"))
    return Steering(proposal, moved=search["drawn_from"] == "proposal")


def weight_mismatch(row: RolloutResult, domain: Domain, campaign_id: int) -> str | None:
    """What is wrong with a steered row's recorded log weight (None: it is the one its own nuisance
    record, proposal and defensive share give, bit for bit)."""
    steering = steering_of(row, domain, campaign_id)
    if steering is None:
        return None
    search = row.extra["search"]
    share, recorded = search.get("defensive"), search.get("log_weight")
    if isinstance(share, bool) or not isinstance(share, float) or not 0 < share < 1:
        return f"row {row.index} search.defensive: {share!r} is not a share in (0, 1)"
    record = row.extra.get(NUISANCE_KEY)
    try:
        weight = 0.0 if record is None else steered_log_weight(record, steering.proposal, share)
    except DomainError as exc:
        return f"row {row.index} nuisance: {exc}"
    if not isinstance(recorded, float) or struct.pack("<d", recorded) != struct.pack("<d", weight):
        return f"row {row.index} search.log_weight: recorded {recorded!r}, its nuisance record gives {weight!r}"
    return None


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
