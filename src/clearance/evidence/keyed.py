"""Which campaigns of a ledger are keyed with this user's key, and keying one that an audit vouched for.

Functions over a ``Ledger`` (as ``audits.py``'s are): the key itself is ``keys.py``; the tags are
written where rows, seals and audits are written, and checked where the chain is (``chain.py``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from clearance.errors import LedgerError

if TYPE_CHECKING:
    from clearance.evidence.ledger import Ledger


def keyed(ledger: Ledger, campaign_id: int) -> bool:
    """Whether the campaign's rows and seal are tagged with this user's key (checked on read)."""
    if campaign_id not in ledger.keyed_cache:
        if (ledger.schema_version or 1) < 5:
            ledger.keyed_cache[campaign_id] = False
            return False
        row = ledger.conn.execute("SELECT key_id FROM campaigns WHERE id = ?", (campaign_id,)).fetchone()
        try:
            mine = ledger.key().id
        except LedgerError:
            if not ledger.readonly:
                raise
            mine = None  # a reader without a usable key sees keyed campaigns as keyed with another key
        ledger.keyed_cache[campaign_id] = bool(row and row[0]) and row[0] == mine
    return ledger.keyed_cache[campaign_id]


def adopt(ledger: Ledger, campaign_id: int) -> None:
    """Key an unkeyed campaign with this user's key — only after ``clearance audit`` re-simulated
    every one of its rows clean, which is what vouches for them (a migrated or pre-key campaign
    becomes resumable evidence this way, never by being opened)."""
    row = ledger.conn.execute("SELECT digest, seal, key_id FROM campaigns WHERE id = ?", (campaign_id,)).fetchone()
    if row is None or row["key_id"] or (ledger.schema_version or 1) < 5:
        return
    key = ledger.key()
    with ledger.conn:
        ledger.conn.execute("BEGIN IMMEDIATE")
        for r in ledger.conn.execute("SELECT idx, digest FROM rollouts WHERE campaign_id = ?", (campaign_id,)).fetchall():
            ledger.conn.execute("UPDATE rollouts SET tag = ? WHERE campaign_id = ? AND idx = ?",
                                (key.tag("row", r["digest"]), campaign_id, r["idx"]))
        for a in ledger.conn.execute("SELECT rowid, digest FROM audits WHERE campaign_id = ? AND digest IS NOT NULL",
                                     (campaign_id,)).fetchall():
            ledger.conn.execute("UPDATE audits SET tag = ? WHERE rowid = ?", (key.tag("audit", a["digest"]), a["rowid"]))
        ledger.conn.execute("UPDATE campaigns SET key_id = ?, tag = ? WHERE id = ?",
                            (key.id, key.tag("campaign", row["digest"], row["seal"] or ""), campaign_id))
    ledger.keyed_cache[campaign_id] = True
