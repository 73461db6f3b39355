"""``LEDGER`` or ``LEDGER:ID``: how a command names a campaign (one parser for every command)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["CampaignRef"]


@dataclass(frozen=True)
class CampaignRef:
    """``LEDGER`` (every campaign in it, or its newest, as the command says) or ``LEDGER:ID``."""

    ledger: Path
    campaign_id: int | None

    @classmethod
    def parse(cls, text: str) -> CampaignRef:
        path, sep, ident = text.rpartition(":")
        if sep and ident.isdigit() and path:
            return cls(Path(path), int(ident))
        return cls(Path(text), None)
