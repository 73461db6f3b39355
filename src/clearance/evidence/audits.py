"""A campaign's audits (``clearance audit``) as a chain of their own (schema ≥ 4).

Each audit record chains the campaign's previous one (the first: the campaign's digest) and
binds the head of the rows it re-simulated, so an inserted, edited or removed audit is refused
on reading, and an audit followed by new rows reads as no longer current. Audits recorded
before schema 4 are not chained by the migration (that would launder an inserted one): they
may only precede the chained ones, and prove nothing.
"""

from __future__ import annotations

import json
import sqlite3
from typing import TYPE_CHECKING, Any

from clearance.errors import LedgerError, expected
from clearance.evidence.chain import audit_digest
from clearance.evidence.codec import canonical_json, now

if TYPE_CHECKING:
    from clearance.evidence.ledger import Ledger


def add_audit(ledger: Ledger, campaign_id: int, checked: list[int], mismatches: list[str]) -> None:
    """Record an audit (``clearance audit``): which rows were re-simulated, what differed;
    chained to the campaign's previous audit and bound to its rows' chain head."""

    ledger.verify(campaign_id)
    previous, _ = _audit_chain(ledger, campaign_id)
    head = _rows_head(ledger, campaign_id)
    at, checked_json, mismatches_json = now(), canonical_json(checked), canonical_json(mismatches)
    digest = audit_digest(previous, head, at, checked_json, mismatches_json)
    tag = ledger.key().tag("audit", digest) if ledger.keyed(campaign_id) else None
    ledger.conn.execute("INSERT INTO audits (campaign_id, at, checked_json, mismatches_json, head, digest, tag) "
                        "VALUES (?, ?, ?, ?, ?, ?, ?)", (campaign_id, at, checked_json, mismatches_json, head, digest,
                                                         tag))


def _rows_head(ledger: Ledger, campaign_id: int) -> str:
    row = ledger.conn.execute("SELECT digest FROM rollouts WHERE campaign_id = ? ORDER BY seq DESC LIMIT 1",
                              (campaign_id,)).fetchone()
    return str(row[0]) if row else str(_campaign_row(ledger, campaign_id)["digest"])


def _campaign_row(ledger: Ledger, campaign_id: int) -> sqlite3.Row:
    return ledger.conn.execute("SELECT * FROM campaigns WHERE id = ?", (campaign_id,)).fetchone()


def _audit_chain(ledger: Ledger, campaign_id: int) -> tuple[str, list[sqlite3.Row]]:
    """The digest the next audit chains from, and the campaign's audit rows, checked:
    unchained rows (recorded before schema 4) may only precede the chained ones."""
    try:
        rows = ledger.conn.execute("SELECT * FROM audits WHERE campaign_id = ? ORDER BY rowid",
                                   (campaign_id,)).fetchall()
    except sqlite3.OperationalError:  # a ledger that was never audited (schema 1)
        rows = []
    if (ledger.schema_version or 1) < 4:  # read, not migrated: nothing is chained yet
        return "", rows
    previous = str(_campaign_row(ledger, campaign_id)["digest"])
    keyed = ledger.keyed(campaign_id)
    chained = False
    for row in rows:
        digest = row["digest"] if "digest" in row.keys() else None
        if digest is None and not chained:
            continue
        want = audit_digest(previous, str(row["head"]), row["at"], row["checked_json"], row["mismatches_json"])
        if digest != want:
            raise LedgerError(expected(f"an untampered audit record ({ledger.path}, campaign {campaign_id})",
                                       f"the audit of {row['at']} changed, inserted or removed"))
        if keyed and not ledger.key().verifies(row["tag"], "audit", digest):
            raise LedgerError(expected(f"an audit record carrying its key's tag ({ledger.path}, campaign "
                                       f"{campaign_id})", f"the audit of {row['at']} without it (forged?)"))
        previous, chained = digest, True
    return previous, rows


def last_audit(ledger: Ledger, campaign_id: int) -> dict[str, Any] | None:
    """The campaign's latest audit (checked), with ``chained`` (recorded under schema ≥ 4) and
    ``current`` (it re-simulated the rows as they are now, not fewer or other ones)."""
    _, rows = _audit_chain(ledger, campaign_id)
    if not rows:
        return None
    row = rows[-1]
    chained = (ledger.schema_version or 1) >= 4 and row["digest"] is not None
    return {"at": row["at"], "checked": json.loads(row["checked_json"]),
            "mismatches": json.loads(row["mismatches_json"]), "chained": chained,
            "current": chained and row["head"] == _rows_head(ledger, campaign_id)}
