"""The evidence ledger (SQLite) and its export."""

from clearance.evidence.export import export_campaign
from clearance.evidence.ledger import Campaign, Ledger

__all__ = ["Campaign", "Ledger", "export_campaign"]
