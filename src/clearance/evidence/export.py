"""Export a campaign's rollouts: CSV, JSON, JSON Lines or Parquet (flat columns, one row per rollout).

Columns: idx, seed, safe, reward, length, end_reason, wall_seconds, error, then ``zeta.*``
(the operating condition), ``touchdown.*`` (the outcome record) and ``pass.*`` (one flag
per constraint); a search campaign's rows add ``search.*`` (generation or stage, log weight, the
nuisance source of a design row; the law they were drawn from as JSON text). Parquet needs pyarrow (``pip install 'clearance[parquet]'``).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from clearance._imports import optional_import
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
        search = (r.extra or {}).get("search") or {}
        row.update({f"search.{k}": (json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else v)
                    for k, v in search.items()})
        rows.append(row)
    return rows


FORMATS = (".csv", ".json", ".jsonl", ".parquet")


def export_campaign(ledger: Ledger, campaign_id: int, out: str | Path) -> Path:
    out = Path(out)
    if out.suffix not in FORMATS:
        raise InvalidInputError(expected(f"an export path ending in {', '.join(FORMATS)}", str(out)))
    if out.suffix == ".parquet":
        _import_pyarrow()
    if out.exists():
        raise InvalidInputError(expected("an export path that does not exist yet (nothing is overwritten)", str(out)))
    rows = flat_rows(ledger, campaign_id)
    campaign = ledger.campaign(campaign_id)
    if out.suffix == ".json":
        payload = {"campaign": campaign.__dict__, "rollouts": rows}
        out.write_text(json.dumps(payload, indent=1) + "\n")
    elif out.suffix == ".jsonl":
        out.write_text("".join(json.dumps(row) + "\n" for row in rows))
    elif out.suffix == ".parquet":
        _write_parquet(out, rows, campaign_id)
    else:
        with open(out, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=_columns(rows))
            w.writeheader()
            w.writerows(rows)
    return out


def _columns(rows: list[dict[str, Any]]) -> list[str]:
    """Every column any row has, in order of first appearance (rows of errored rollouts lack some)."""
    return list(dict.fromkeys(k for row in rows for k in row))


def _import_pyarrow() -> Any:
    return optional_import("pyarrow.parquet", "a .parquet export", "parquet")


def _write_parquet(out: Path, rows: list[dict[str, Any]], campaign_id: int) -> None:
    pa = _import_pyarrow()
    import pyarrow.parquet as pq

    # Column by column: a ζ parameter may be a bool in one preset and a number in another.
    arrays = {c: [row.get(c) for row in rows] for c in _columns(rows)}
    table = pa.table({c: _column(pa, v) for c, v in arrays.items()},
                     metadata={"clearance.campaign_id": str(campaign_id)})
    pq.write_table(table, out)


def _column(pa: Any, values: list[Any]) -> Any:
    if any(isinstance(v, float) for v in values) and all(
            (isinstance(v, (int, float)) and not isinstance(v, bool)) or v is None for v in values):
        values = [None if v is None else float(v) for v in values]
    kinds = {type(v) for v in values if v is not None}
    if len(kinds) > 1 and kinds != {int, float}:
        # Mixed kinds in one column (true in one preset, 0.5 in another): Parquet columns hold one
        # type, so the column is written as JSON text, which keeps every value exactly.
        return pa.array([None if v is None else json.dumps(v) for v in values], type=pa.string())
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, OverflowError):
        return pa.array([None if v is None else json.dumps(v) for v in values], type=pa.string())
