"""The shape every campaign and rollout row must have before anything reads it (issue 34, item 6).

The chain vouches that a row is what was written, not that what was written is well formed:
a ledger re-chained by whoever holds the key (or written by a bug) may hold a controller that
is a JSON list, a spec without constraints, a negative seed. Each reader would then fail on
its own, deep inside, with an internal error. These checks run where rows are parsed
(``Ledger``), so a malformed one is one line, exit 2, naming the campaign and the field.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from clearance.errors import LedgerError, expected

#: For each JSON field of a campaign: the keys it must hold (with the type each must have).
CAMPAIGN_FIELDS: dict[str, dict[str, type | tuple[type, ...]]] = {
    "controller": {"name": str, "sha256": str},  # what every schema since 1 records
    "spec": {"name": str, "constraints": list},
    "conditions": {"name": str, "parameters": dict},
    "rule": {"rule": str},
    "versions": {},
}
MAX_SEED = 2**63


def check_campaign(campaign_id: int, fields: Mapping[str, Any], master_seed: Any, summary: Any) -> None:
    """Refuse a campaign row whose fields are not of the schema's shape."""
    def refuse(what: str, got: str) -> LedgerError:
        return LedgerError(expected(f"a well-formed ledger (campaign {campaign_id}: {what})", got))

    for field, keys in CAMPAIGN_FIELDS.items():
        value = fields[field]
        if not isinstance(value, dict):
            raise refuse(f"{field} a JSON object", type(value).__name__)
        for key, kind in keys.items():
            if not isinstance(value.get(key), kind):
                raise refuse(f"{field}.{key} present", "missing" if key not in value else type(value[key]).__name__)
    for c in fields["spec"]["constraints"]:
        if not isinstance(c, dict) or not isinstance(c.get("name"), str) or not isinstance(c.get("quantity"), str):
            raise refuse("each spec constraint an object with a name and a quantity", str(c)[:80])
    if type(master_seed) is not int or not 0 <= master_seed < MAX_SEED:
        raise refuse("a master seed 0 ≤ seed < 2**63", repr(master_seed)[:40])
    if summary is not None and not isinstance(summary, dict):
        raise refuse("a summary that is a JSON object", type(summary).__name__)


def check_row(campaign_id: int, index: Any, conditions: Any, record: Any, flags: Any, extra: Any) -> None:
    """Refuse a rollout row whose JSON fields are not objects of the schema's shape."""
    where = f"campaign {campaign_id}, row {index}"
    for name, value in (("conditions", conditions), ("record", record), ("flags", flags), ("extra", extra)):
        if not isinstance(value, dict):
            raise LedgerError(expected(f"a well-formed ledger ({where}: {name} a JSON object)", type(value).__name__))
    if not all(isinstance(v, bool) for v in flags.values()):
        raise LedgerError(expected(f"a well-formed ledger ({where}: flags true or false)", str(flags)[:80]))
