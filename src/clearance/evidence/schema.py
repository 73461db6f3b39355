"""The ledger's schema: its tables, the format mark, and the check every open makes of an
existing file (format, schema version, integrity, tables), migrating an older schema forward
(``migrate.py``)."""

from __future__ import annotations

import sqlite3
import time
from pathlib import Path
from typing import TYPE_CHECKING

from clearance.errors import LedgerError, expected
from clearance.evidence.migrate import OLDEST_SCHEMA_VERSION, SCHEMA_VERSION, migrate

if TYPE_CHECKING:
    from clearance.evidence.ledger import Ledger

FORMAT = "clearance-ledger"

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS campaigns (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    domain TEXT NOT NULL,
    controller_name TEXT NOT NULL,
    controller_sha256 TEXT NOT NULL,
    controller_json TEXT NOT NULL,
    spec_json TEXT NOT NULL,
    conditions_json TEXT NOT NULL,
    rule_json TEXT NOT NULL,
    mode TEXT NOT NULL,
    master_seed INTEGER NOT NULL,
    on_error TEXT NOT NULL,
    versions_json TEXT NOT NULL,
    status TEXT NOT NULL,
    decision TEXT,
    stopping_time INTEGER,
    summary_json TEXT,
    digest TEXT,
    seal TEXT,
    key_id TEXT,
    tag TEXT
);
CREATE TABLE IF NOT EXISTS audits (
    campaign_id INTEGER NOT NULL REFERENCES campaigns(id),
    at TEXT NOT NULL,
    checked_json TEXT NOT NULL,
    mismatches_json TEXT NOT NULL,
    head TEXT,
    digest TEXT,
    tag TEXT
);
CREATE TABLE IF NOT EXISTS rollouts (
    campaign_id INTEGER NOT NULL REFERENCES campaigns(id),
    idx INTEGER NOT NULL,
    seed INTEGER NOT NULL,
    safe INTEGER NOT NULL,
    reward REAL NOT NULL,
    length INTEGER NOT NULL,
    end_reason TEXT NOT NULL,
    conditions_json TEXT NOT NULL,
    record_json TEXT NOT NULL,
    flags_json TEXT NOT NULL,
    wall_seconds REAL NOT NULL,
    error TEXT,
    extra_json TEXT,
    seq INTEGER,
    digest TEXT,
    tag TEXT,
    PRIMARY KEY (campaign_id, idx)
) WITHOUT ROWID;
"""


def initialize(conn: sqlite3.Connection, path: Path) -> None:
    """Create the tables and the format mark in a new ledger."""
    try:
        with conn:
            conn.executescript(SCHEMA)
            conn.execute("INSERT OR REPLACE INTO meta VALUES ('format', ?), ('schema_version', ?)",
                         (FORMAT, str(SCHEMA_VERSION)))
    except sqlite3.OperationalError as exc:
        raise LedgerError(expected("a writable ledger path", f"{path} ({exc})")) from None


def check_format(ledger: Ledger) -> None:
    """Check an existing file is a clearance ledger of a schema this version reads, intact and
    with its tables (setting ``ledger.schema_version``); migrate an older one opened for writing,
    every campaign verified first."""
    try:
        row = _format_row(ledger.conn)
    except sqlite3.DatabaseError as exc:
        row = _format_row_again(ledger, exc)
    if row is None and not ledger.readonly and _holds_nothing(ledger.conn):
        # A creation that was interrupted (a signal, a full disk) before the schema was
        # committed left an SQLite file with no tables: no evidence in it, start afresh.
        initialize(ledger.conn, ledger.path)
        return
    if row is None or row[0] != FORMAT:
        raise LedgerError(expected("a clearance ledger", f"{ledger.path} (an SQLite file of another kind)"))
    version = ledger.conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
    try:
        ledger.schema_version = int(version[0]) if version else None
    except ValueError:
        ledger.schema_version = None
    if ledger.schema_version is None or not OLDEST_SCHEMA_VERSION <= ledger.schema_version <= SCHEMA_VERSION:
        raise LedgerError(expected(f"ledger schema version {OLDEST_SCHEMA_VERSION} … {SCHEMA_VERSION}",
                                   version[0] if version else None))
    check = ledger.conn.execute("PRAGMA quick_check").fetchone()[0]
    if check != "ok":
        raise LedgerError(expected("an intact ledger", f"{ledger.path} (integrity check: {check})"))
    tables = {r[0] for r in ledger.conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    missing = sorted({"meta", "campaigns", "rollouts"} - tables)
    if missing:
        raise LedgerError(expected("a ledger with its tables (meta, campaigns, rollouts)",
                                   f"{ledger.path} without {', '.join(missing)}"))
    if ledger.schema_version < SCHEMA_VERSION and not ledger.readonly:
        for c in ledger.campaigns():  # every old row is checked before it is migrated
            ledger.verify(c.id)
        migrate(ledger)


def _format_row_again(ledger: Ledger, exc: sqlite3.DatabaseError) -> sqlite3.Row | None:
    """After a DatabaseError reading the format: None for a file of another kind (not an SQLite
    database, or one without our tables); anything else — busy, momentarily unopenable (a WAL
    another process is just checkpointing), an image read as malformed while another process
    finished with it — is tried once more after a pause, then said as what it is."""
    if "not a database" in str(exc) or "no such table" in str(exc):
        return None
    time.sleep(0.5)
    try:
        return _format_row(ledger.conn)
    except sqlite3.DatabaseError as again:
        raise LedgerError(expected("a readable ledger", f"{ledger.path} ({again})")) from None


def _format_row(conn: sqlite3.Connection) -> sqlite3.Row | None:
    row: sqlite3.Row | None = conn.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()
    return row


def _holds_nothing(conn: sqlite3.Connection) -> bool:
    try:
        return conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0] == 0
    except sqlite3.DatabaseError:
        return False
