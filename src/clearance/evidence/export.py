"""Export a campaign's rollouts to CSV or JSON (flat columns, one row per rollout)."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from clearance.errors import InvalidInputError, expected
from clearance.evidence.ledger import Ledger


def flat_rows(ledger: Ledger, campaign_id: int) -> list[dict[str, Any]]:
    rows = []
    for r in ledger.rollouts(campaign_id):
        row: dict[str, Any] = {"idx": r.index, "seed": r.seed, "safe": int(r.safe), "reward": r.reward,
                               "length": r.length, "end_reason": r.end_reason, "wall_seconds": r.wall_seconds,
                               "error": r.error or ""}
        row.update({f"zeta.{k}": v for k, v in r.conditions.items()})
        row.update({f"touchdown.{k}": v for k, v in r.record.items()})
        row.update({f"pass.{k}": int(v) for k, v in r.flags.items()})
        rows.append(row)
    return rows


def export_campaign(ledger: Ledger, campaign_id: int, out: str | Path) -> Path:
    out = Path(out)
    if out.suffix not in (".csv", ".json"):
        raise InvalidInputError(expected("an export path ending in .csv or .json", str(out)))
    if out.exists():
        raise InvalidInputError(expected("an export path that does not exist yet (nothing is overwritten)", str(out)))
    rows = flat_rows(ledger, campaign_id)
    campaign = ledger.campaign(campaign_id)
    if out.suffix == ".json":
        payload = {"campaign": campaign.__dict__, "rollouts": rows}
        out.write_text(json.dumps(payload, indent=1) + "\n")
    else:
        columns: list[str] = []
        for row in rows:
            columns.extend(k for k in row if k not in columns)
        with open(out, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=columns)
            w.writeheader()
            w.writerows(rows)
    return out
