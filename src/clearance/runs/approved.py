"""An approved campaign, read back for what comes after approval (``monitor``, ``attest``).

The decision is the one its rows give under its rule (the ledger refuses a stored decision its
rows do not give, ``evidence/chain.check_decision``); what is refused here is everything that is
not an approval a third party could rely on: a search campaign, a campaign that did not
approve, a migrated campaign no audit has verified yet.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from clearance.errors import LedgerError, expected
from clearance.evidence.campaigns import Campaign, not_evidence
from clearance.evidence.ledger import Ledger
from clearance.evidence.migrate import UNVERIFIED
from clearance.evidence.refs import CampaignRef
from clearance.evidence.store import existing_ledger
from clearance.stats.posterior import Posterior

__all__ = ["ApprovedCampaign", "read_approved"]


@dataclass(frozen=True)
class ApprovedCampaign:
    ledger: Path
    campaign: Campaign
    #: The capability the approval certified: P(p ≥ p0 | evidence) crossed the rule's threshold.
    p0: float
    successes: int
    trials: int
    posterior: Posterior
    #: SHA-256 of the campaign's identity, and the seal binding its decision to its rows' chain.
    campaign_digest: str
    seal: str

    @property
    def ref(self) -> str:
        return f"{self.ledger}:{self.campaign.id}"


def read_approved(text: str | Path, *, purpose: str) -> ApprovedCampaign:
    """``LEDGER`` (its newest campaign) or ``LEDGER:ID``, as an approved, verified campaign.

    Raises:
        LedgerError: not a ledger, a search campaign, not approved, or unverified (exit 2).
    """
    ref = CampaignRef.parse(str(text))
    path = existing_ledger(ref.ledger)
    with Ledger(path, create=False, readonly=True) as ledger:
        c = ledger.campaign(ref.campaign_id)
        if c.is_search:
            raise not_evidence(c.id, c.mode, f"to {purpose}")
        if c.status == UNVERIFIED:
            raise LedgerError(expected(f"a verified campaign to {purpose}",
                                       f"campaign {c.id}, migrated and not yet audited (run clearance audit --all)"))
        if c.decision != "approve":
            raise LedgerError(expected(f"an approved campaign to {purpose}",
                                       f"campaign {c.id}: {c.decision or 'no decision'} ({c.status})"))
        used = c.used(ledger.rollouts(c.id))
        digest, seal = ledger.seal(c.id)
    rule = c.decision_rule()
    s = sum(int(r.safe) for r in used)
    return ApprovedCampaign(path, c, rule.p0, s, len(used), rule.prior.update(s, len(used)), digest, seal)
