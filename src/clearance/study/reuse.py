"""The study's reuse-or-run of a validation campaign: a campaign the ledger already holds with the
same identity is resumed (finished, its rows read), any other is run — so an interrupted or
repeated study computes each campaign once."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from clearance.campaign import CampaignSettings, identity_of, run_campaign
from clearance.evidence.ledger import Ledger
from clearance.evidence.matching import find_matching
from clearance.evidence.records import RolloutResult


def reuse_or_run(ledger_path: Path, base: dict[str, Any], **kw: Any) -> tuple[dict[str, Any], list[RolloutResult]]:
    """(the campaign's payload, its rows), from the ledger at ``ledger_path`` when it holds them."""
    # The study measures rules and controllers: a reference campaign of fixed N under a table that
    # cannot approve at N is a measurement, not a gate.
    settings = CampaignSettings(**base, **kw, ledger=ledger_path, allow_no_approval=True, accept_unkeyed=True)
    with Ledger(ledger_path) as ledger:
        match = find_matching(ledger, identity_of(settings), accept_unkeyed=True)
    if match is not None:
        settings.resume, settings.campaign_id = True, match.id
    summary = run_campaign(settings)
    return summary.payload, summary.results
