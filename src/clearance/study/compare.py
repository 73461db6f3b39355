"""Campaigns side by side: the rows of ``clearance compare`` (the view a team picks a checkpoint from).

For each campaign: its decision, the evidence the decision used (n, S), the posterior
Beta(α0 + S, β0 + F) (eq:beta_posterior), q = P(p ≥ p0) under its own rule, per-constraint
pass rates, and P(best) — the posterior probability that its capability is the highest of
the set (stats.ranking, one Gauss–Legendre integral). Ties in P(p ≥ p0) and P(best) fall
back to the posterior mean, as in the study's ranking.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.evidence.ledger import Ledger
from clearance.evidence.refs import CampaignRef
from clearance.evidence.store import existing_ledger
from clearance.stats import probability_best


def _search_row(ref: CampaignRef, ledger: Ledger, campaign: Any) -> dict[str, Any]:
    """A search campaign, shown as what it is: what it found, never a posterior."""
    rows = list(ledger.rollouts(campaign.id))
    summary = campaign.summary or {}
    return {"ledger": str(ref.ledger), "campaign_id": campaign.id, "controller": campaign.controller_name,
            "sha256": campaign.controller.get("sha256"), "conditions": campaign.conditions.get("name"),
            "mode": campaign.mode, "status": campaign.status, "evidence": False, "rank": None,
            "rollouts": len(rows), "failures": sum(not r.safe for r in rows),
            "method": campaign.rule.get("method"), "estimate": summary.get("estimate"),
            "modes": len(summary.get("modes") or [])}


def _row(ref: CampaignRef, ledger: Ledger) -> dict[str, Any]:
    campaign = ledger.campaign(ref.campaign_id)
    if campaign.is_search:
        return _search_row(ref, ledger, campaign)
    used = campaign.used(ledger.rollouts(campaign.id))
    s = sum(int(r.safe) for r in used)
    rule = campaign.decision_rule()
    post = rule.prior.update(s, len(used))
    lo, hi = post.credible_interval(0.95)
    names = list(used[0].flags) if used else []
    return {"ledger": str(ref.ledger), "campaign_id": campaign.id, "controller": campaign.controller_name,
            "sha256": campaign.controller.get("sha256"), "conditions": campaign.conditions.get("name"),
            "mode": campaign.mode, "evidence": True, "decision": campaign.decision or "continue",
            "status": campaign.status,
            "trials": len(used), "successes": s, "p0": rule.p0,
            "posterior_alpha": post.alpha, "posterior_beta": post.beta, "posterior_mean": post.mean,
            "credible_interval": [lo, hi], "approval_probability": post.approval_probability(rule.p0),
            "constraint_pass_rates": {c: sum(r.flags.get(c, False) for r in used) / len(used) for c in names}
            if used else {}}


def compare_campaigns(refs: list[CampaignRef]) -> list[dict[str, Any]]:
    """One row per campaign, ranked by P(p ≥ p0), then P(best), then the posterior mean; search
    campaigns (``evidence`` false) follow, unranked: they are no approval evidence."""
    if not refs:
        raise InvalidInputError(expected("at least one ledger to compare", "none"))
    everything: list[dict[str, Any]] = []
    for ref in refs:
        with Ledger(existing_ledger(ref.ledger), create=False, readonly=True) as ledger:
            # A ledger named alone is every campaign in it (it was its last one only).
            ids = [ref.campaign_id] if ref.campaign_id is not None else [c.id for c in ledger.campaigns()]
            everything.extend(_row(CampaignRef(ref.ledger, i), ledger) for i in ids)
    rows = [r for r in everything if r["evidence"]]
    searches = [r for r in everything if not r["evidence"]]
    if not rows:
        return searches
    p0s = {r["p0"] for r in rows}
    if len(p0s) > 1:
        raise InvalidInputError(expected("campaigns judged against one p0", f"p0 values {sorted(p0s)}"))
    best = probability_best(np.array([r["posterior_alpha"] for r in rows]), np.array([r["posterior_beta"] for r in rows]))
    for r, pb in zip(rows, best):
        r["probability_best"] = float(pb)
    rows.sort(key=lambda r: (-r["approval_probability"], -r["probability_best"], -r["posterior_mean"]))
    for rank, r in enumerate(rows, 1):
        r["rank"] = rank
    return rows + searches
