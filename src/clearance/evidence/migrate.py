"""Ledger schema migrations, run when a writer opens an older ledger.

Every campaign is verified under its old schema first (``verify_campaign``), so a tampered
row is refused rather than chained; then the steps run in one transaction, so a migration
interrupted at any point leaves the old ledger as it was.

- 1 → 2: the digest chain (``seq`` and ``digest`` per rollout, ``digest`` and ``seal`` per
  campaign); rows are chained in index order (schema 1 did not record arrival order).
  Schema 1 had no chain, so nothing shows its rows were not edited — or that a newer ledger
  was not edited and then downgraded to pass as one: every campaign is sealed with status
  ``unverified`` (``UNVERIFIED``), shown as such by every reader and refused as ``--resume``
  evidence until ``clearance audit --all`` re-simulates every row of it clean.
- 2 → 3: ``rollouts.touchdown_json`` is renamed ``record_json`` (the domain's per-rollout
  record; a plug-in domain's record need not be a touchdown). Digests cover values, not
  column names, so every chain stays valid.
- 3 → 4: ``audits`` gains ``head`` and ``digest``: each audit record chains the campaign's
  previous one and binds the rows' chain head it re-simulated (``chain.audit_digest``).
  Audits recorded before are *not* chained by the migration (that would launder an inserted
  one): readers show them as unchained, and only a new ``clearance audit`` counts.
- 4 → 5: the keyed chain (``keys.py``): ``campaigns.key_id`` and ``tag``, ``rollouts.tag``,
  ``audits.tag``. Campaigns written before stay unkeyed (NULL): the migration cannot key them
  without vouching for rows it did not write; they read as ``unkeyed``. (Tags found in a
  ledger that says it is older were left by a downgrade: cleared, never trusted.)

A reader of an older ledger does not migrate it: ``Ledger.select_rollouts`` names the old
column ``record_json`` in its queries.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from clearance.evidence.chain import ROW_COLUMNS, campaign_digest, row_digest, seal_digest

if TYPE_CHECKING:
    from clearance.evidence.ledger import Ledger

#: The schema this version of clearance writes.
SCHEMA_VERSION = 5
#: The oldest schema it reads (and migrates when it writes).
OLDEST_SCHEMA_VERSION = 1
#: The status of a campaign that came from an unchained ledger, until a full audit.
UNVERIFIED = "unverified"


def select_rollouts(schema_version: int) -> str:
    """``SELECT`` of rollout rows exposing the current column names under any schema."""
    if schema_version >= 3:
        return "SELECT * FROM rollouts"
    return "SELECT *, touchdown_json AS record_json FROM rollouts"


def migrate(ledger: Ledger) -> None:
    """Bring ``ledger`` (opened for writing, every campaign verified) to ``SCHEMA_VERSION``."""
    conn = ledger.conn
    with conn:
        conn.execute("BEGIN IMMEDIATE")
        if ledger.schema_version == 1:
            _chain(ledger)
        if (ledger.schema_version or 1) < 3:
            conn.execute("ALTER TABLE rollouts RENAME COLUMN touchdown_json TO record_json")
        _chain_audits(ledger)
        _key_columns(ledger)
        conn.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION),))
    ledger.schema_version = SCHEMA_VERSION


def _chain(ledger: Ledger) -> None:
    """Schema 1 → 2 (in the caller's transaction): add the columns, then chain every
    campaign's rows in index order (their arrival order was not recorded)."""
    conn = ledger.conn
    for table, col in (("campaigns", "digest"), ("campaigns", "seal"), ("rollouts", "seq"),
                       ("rollouts", "digest")):
        conn.execute(f"ALTER TABLE {table} ADD COLUMN {col} {'INTEGER' if col == 'seq' else 'TEXT'}")
    for crow in conn.execute("SELECT * FROM campaigns ORDER BY id").fetchall():
        head = base = campaign_digest(crow)
        rows = conn.execute(f"{ledger.select_rollouts} WHERE campaign_id = ? ORDER BY idx", (crow["id"],)).fetchall()
        for k, row in enumerate(rows):
            head = row_digest(head, tuple(row[col] for col in ROW_COLUMNS))
            conn.execute("UPDATE rollouts SET seq = ?, digest = ? WHERE campaign_id = ? AND idx = ?",
                         (k, head, crow["id"], row["idx"]))
        seal = seal_digest(base, head, UNVERIFIED, crow["decision"], crow["stopping_time"], crow["summary_json"])
        conn.execute("UPDATE campaigns SET digest = ?, seal = ?, status = ? WHERE id = ?",
                     (base, f"{len(rows)}:{seal}", UNVERIFIED, crow["id"]))


def _chain_audits(ledger: Ledger) -> None:
    """Schema 3 → 4: the audit columns (absent from ledgers never audited, or downgraded)."""
    conn = ledger.conn
    conn.execute("CREATE TABLE IF NOT EXISTS audits (campaign_id INTEGER NOT NULL, at TEXT NOT NULL, "
                 "checked_json TEXT NOT NULL, mismatches_json TEXT NOT NULL)")
    have = {row[1] for row in conn.execute("PRAGMA table_info(audits)")}
    for col in ("head", "digest"):
        if col not in have:
            conn.execute(f"ALTER TABLE audits ADD COLUMN {col} TEXT")


def _key_columns(ledger: Ledger) -> None:
    """Schema 4 → 5: the tag columns of the keyed chain, NULL (unkeyed) for what is there."""
    conn = ledger.conn
    for table, cols in (("campaigns", ("key_id", "tag")), ("rollouts", ("tag",)), ("audits", ("tag",))):
        have = {row[1] for row in conn.execute(f"PRAGMA table_info({table})")}
        for col in cols:
            if col not in have:
                conn.execute(f"ALTER TABLE {table} ADD COLUMN {col} TEXT")
        # A ledger that says it is older than 5 but holds tags was downgraded (its chain may have
        # been rewritten since): none of them is vouched for, so none is kept.
        conn.execute(f"UPDATE {table} SET {', '.join(f'{c} = NULL' for c in cols)}")
