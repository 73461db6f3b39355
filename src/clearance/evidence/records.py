"""The record of one rollout: the unit of evidence (DESIGN.md, data model)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class RolloutResult:
    """One finished rollout, as stored in the ledger (DESIGN.md, data model)."""

    index: int
    seed: int
    conditions: dict[str, Any]
    record: dict[str, float | None]
    flags: dict[str, bool]
    safe: bool
    reward: float
    length: int
    end_reason: str
    wall_seconds: float
    error: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def errored(self) -> bool:
        return self.end_reason == "error"
