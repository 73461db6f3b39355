"""The evidence ledger (SQLite) and its export."""

from clearance.evidence.campaigns import Campaign
from clearance.evidence.export import export_campaign
from clearance.evidence.ledger import Ledger

__all__ = ["Campaign", "Ledger", "export_campaign"]
