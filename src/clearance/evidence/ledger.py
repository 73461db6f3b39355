"""The evidence ledger: one SQLite file (WAL) of campaigns and their rollouts.

Every rollout is committed as it arrives, so a campaign killed at any moment loses at
most the rollouts still running. ``(campaign_id, idx)`` is the primary key: a rollout can
never be stored twice. A campaign's identity (controller hash, safety spec, condition
distribution, rule, master seed, domain) is fixed when it is created; resuming checks
every part and refuses on any mismatch (``matching.py``), so evidence of two campaigns never mixes.

This module holds the rows and the chain heads; the file and its lock are ``store.py``, the
schema and its migrations ``schema.py`` / ``migrate.py``, a campaign's row ``campaigns.py``,
the chain ``chain.py``, audits ``audits.py``, keys ``keys.py`` / ``keyed.py``.
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from clearance.errors import LedgerError, expected
from clearance.evidence.campaigns import Campaign, parse_campaign
from clearance.evidence.chain import campaign_digest, row_digest, seal_digest, verify_campaign
from clearance.evidence.codec import canonical_json, now
from clearance.evidence.keys import Key, load_key
from clearance.evidence.migrate import OLDEST_SCHEMA_VERSION, SCHEMA_VERSION, UNVERIFIED, select_rollouts
from clearance.evidence.records import RolloutResult
from clearance.evidence.schema import check_format, initialize
from clearance.evidence.shapes import check_row
from clearance.evidence.store import WriteLock, check_in_place, connect, file_identity, ledger_path


class Ledger:
    """A clearance ledger file. Use as a context manager."""

    def __init__(self, path: str | Path, *, create: bool = True, readonly: bool = False) -> None:
        #: Per campaign: (next seq, digest of the last row), and the campaigns verified this open.
        self._heads: dict[int, tuple[int, str]] = {}
        self._verified: set[int] = set()
        #: This user's key, once a write or a keyed read needs it; per campaign, whether it is keyed with it.
        self._key: Key | None = None
        self.keyed_cache: dict[int, bool] = {}  # filled by evidence/keyed.py
        self._lock: WriteLock | None = None
        self.readonly = readonly
        if str(path) == ":memory:":
            # Evidence kept for this process only (validate without --ledger).
            self.path = Path(":memory:")
            self.conn = sqlite3.connect(":memory:", isolation_level=None)
            self.conn.row_factory = sqlite3.Row
            self._file: tuple[int, int] | None = None
            self.readonly = False
            initialize(self.conn, self.path)
            return
        self.path, exists = ledger_path(Path(path), create=create, readonly=readonly)
        self._lock = None if readonly else WriteLock(self.path)
        try:
            self.conn = connect(self.path, readonly=readonly)
            if exists:
                check_format(self)
            else:
                initialize(self.conn, self.path)
            self._file = file_identity(self.path)
        except sqlite3.DatabaseError as exc:
            self._release()
            raise LedgerError(expected("a clearance ledger (SQLite)", f"{self.path} ({exc})")) from None
        except LedgerError:
            self._release()
            raise

    def _release(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    schema_version: int | None = SCHEMA_VERSION

    @property
    def select_rollouts(self) -> str:
        """``SELECT`` of rollout rows with this version's column names (an older ledger opened
        read-only is not migrated)."""
        return select_rollouts(self.schema_version or OLDEST_SCHEMA_VERSION)

    def verify(self, campaign_id: int) -> None:
        """Check a campaign's chain, seal and invariants once per open (``verify_campaign``):
        every read of a campaign's data goes through here, so a big ledger costs only the
        campaigns a command touches."""
        if campaign_id not in self._verified:
            row = self.conn.execute("SELECT * FROM campaigns WHERE id = ?", (campaign_id,)).fetchone()
            if row is not None:
                verify_campaign(self, parse_campaign(row))
            self._verified.add(campaign_id)

    def check_still_in_place(self) -> None:
        """Refuse (exit 4) when the ledger's path no longer names the file this ledger writes."""
        check_in_place(self.path, self._file)

    def close(self) -> None:
        self.conn.close()
        self._release()

    def __enter__(self) -> Ledger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- campaigns ----------------------------------------------------------------
    def create_campaign(self, *, domain: str, controller: Mapping[str, Any], spec: Mapping[str, Any],
                        conditions: Mapping[str, Any], rule: Mapping[str, Any], mode: str, master_seed: int,
                        on_error: str, versions: Mapping[str, Any]) -> int:
        at = now()
        cur = self.conn.execute(
            "INSERT INTO campaigns (created_at, updated_at, domain, controller_name, controller_sha256, "
            "controller_json, spec_json, conditions_json, rule_json, mode, master_seed, on_error, versions_json, "
            "status) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'running')",
            (at, at, domain, controller["name"], controller["sha256"], canonical_json(controller),
             canonical_json(spec), canonical_json(conditions), canonical_json(rule), mode, int(master_seed),
             on_error, canonical_json(versions)),
        )
        cid = int(cur.lastrowid or 0)  # an INSERT always sets it
        row = self.conn.execute("SELECT * FROM campaigns WHERE id = ?", (cid,)).fetchone()
        digest = campaign_digest(row)
        seal = f"0:{seal_digest(digest, digest, 'running', None, None, None)}"
        key = self.key()
        self.conn.execute("UPDATE campaigns SET digest = ?, seal = ?, key_id = ?, tag = ? WHERE id = ?",
                          (digest, seal, key.id, key.tag("campaign", digest, seal), cid))
        self.keyed_cache[cid] = True
        self._verified.add(cid)
        return cid

    def key(self) -> Key:
        """This user's ledger key (``evidence/keys.py``), loaded on the first write that needs it."""
        if self._key is None:
            self._key = load_key()
        return self._key

    def keyed(self, campaign_id: int) -> bool:
        """Whether the campaign is tagged with this user's key (``evidence/keyed.py``; cached: every
        row written asks)."""
        if campaign_id in self.keyed_cache:
            return self.keyed_cache[campaign_id]
        from clearance.evidence.keyed import keyed

        return keyed(self, campaign_id)

    def campaign(self, campaign_id: int | None = None) -> Campaign:
        """A campaign by id, or the most recent one."""
        if campaign_id is None:
            row = self.conn.execute("SELECT * FROM campaigns ORDER BY id DESC LIMIT 1").fetchone()
            if row is None:
                raise LedgerError(expected("a ledger holding at least one campaign", f"{self.path} (empty)"))
        else:
            row = self.conn.execute("SELECT * FROM campaigns WHERE id = ?", (int(campaign_id),)).fetchone()
            if row is None:
                ids = [r[0] for r in self.conn.execute("SELECT id FROM campaigns ORDER BY id")]
                raise LedgerError(expected(f"a campaign id among {ids}", campaign_id))
        self.verify(row["id"])
        return self.shown(row)

    def campaigns(self) -> list[Campaign]:
        rows = self.conn.execute("SELECT * FROM campaigns ORDER BY id").fetchall()
        for r in rows:
            self.verify(r["id"])
        return [self.shown(r) for r in rows]

    def shown(self, row: sqlite3.Row) -> Campaign:
        """A verified campaign as readers see it: one of an unchained (schema-1) ledger, read
        without migrating, is unverified as a migrated one would be."""
        campaign = parse_campaign(row)
        if self.schema_version == 1:
            campaign.status = UNVERIFIED
        key_id = row["key_id"] if "key_id" in row.keys() else None
        campaign.keyed = "unkeyed" if not key_id else "verified" if self.keyed(row["id"]) else "another key"
        return campaign

    def mark_verified(self, campaign_id: int) -> None:
        """After an audit re-simulated every row clean: the campaign's status from its decision."""
        c = self.campaign(campaign_id)
        if c.status == UNVERIFIED:
            self.set_status(campaign_id, "decided" if c.decision in ("approve", "reject") else "undecided",
                            decision=c.decision, stopping_time=c.stopping_time, summary=c.summary)

    def adopt(self, campaign_id: int) -> None:
        """Key an unkeyed campaign after a full clean audit (``evidence/keyed.py``)."""
        from clearance.evidence.keyed import adopt

        adopt(self, campaign_id)

    def set_status(self, campaign_id: int, status: str, *, decision: str | None = None,
                   stopping_time: int | None = None, summary: Mapping[str, Any] | None = None) -> None:
        summary_json = canonical_json(summary) if summary is not None else None
        base = self.conn.execute("SELECT digest FROM campaigns WHERE id = ?", (campaign_id,)).fetchone()[0]
        n, head = self._head(campaign_id)
        seal = f"{n}:{seal_digest(base, head, status, decision, stopping_time, summary_json)}"
        tag = self.key().tag("campaign", base, seal) if self.keyed(campaign_id) else None
        self.conn.execute(
            "UPDATE campaigns SET status = ?, decision = ?, stopping_time = ?, summary_json = ?, updated_at = ?, "
            "seal = ?, tag = ? WHERE id = ?",
            (status, decision, stopping_time, summary_json, now(), seal, tag, campaign_id),
        )

    def seal(self, campaign_id: int) -> tuple[str, str]:
        """(campaign digest, seal) of a verified campaign: its identity's SHA-256 and the digest
        binding its status, decision and summary to its chain's head (what an attestation names)."""
        self.verify(campaign_id)
        row = self.conn.execute("SELECT digest, seal FROM campaigns WHERE id = ?", (campaign_id,)).fetchone()
        return str(row["digest"] or ""), str(row["seal"] or "")

    def _head(self, campaign_id: int) -> tuple[int, str]:
        """(next seq, digest of the last row) of a campaign's chain (the campaign digest if empty)."""
        heads = self._heads
        if campaign_id not in heads:
            row = self.conn.execute("SELECT seq, digest FROM rollouts WHERE campaign_id = ? ORDER BY seq DESC LIMIT 1",
                                    (campaign_id,)).fetchone()
            if row is None or row["seq"] is None:
                base = self.conn.execute("SELECT digest FROM campaigns WHERE id = ?", (campaign_id,)).fetchone()
                heads[campaign_id] = (0, base[0] if base else "")
            else:
                heads[campaign_id] = (int(row["seq"]) + 1, row["digest"])
        return heads[campaign_id]

    # -- rollouts -----------------------------------------------------------------
    def add_rollout(self, campaign_id: int, r: RolloutResult) -> None:
        """Store one rollout and commit it (autocommit: each statement is its own transaction),
        chained to the previous row of its campaign."""
        values = (campaign_id, r.index, r.seed, int(r.safe), r.reward, r.length, r.end_reason,
                  canonical_json(r.conditions), canonical_json(r.record), canonical_json(r.flags), r.wall_seconds,
                  r.error, canonical_json(r.extra) if r.extra else None)
        seq, head = self._head(campaign_id)
        digest = row_digest(head, values[1:])
        tag = self.key().tag("row", digest) if self.keyed(campaign_id) else None
        self.conn.execute("INSERT INTO rollouts VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                          (*values, seq, digest, tag))
        self._heads[campaign_id] = (seq + 1, digest)

    def add_rollouts(self, campaign_id: int, results: Iterable[RolloutResult]) -> None:
        """Many rollouts in one transaction (bulk import, benchmarks)."""
        with self.conn:
            self.conn.execute("BEGIN")
            for r in results:
                self.add_rollout(campaign_id, r)

    def indices(self, campaign_id: int) -> set[int]:
        return {row[0] for row in self.conn.execute("SELECT idx FROM rollouts WHERE campaign_id = ?", (campaign_id,))}

    def rollouts(self, campaign_id: int) -> Iterator[RolloutResult]:
        """The campaign's rollouts in index order."""
        self.verify(campaign_id)
        for row in self.conn.execute(f"{self.select_rollouts} WHERE campaign_id = ? ORDER BY idx", (campaign_id,)):
            try:
                parts = [json.loads(row[c]) if row[c] else {} for c in ("conditions_json", "record_json", "flags_json",
                                                                         "extra_json")]
            except (TypeError, ValueError, RecursionError):
                raise LedgerError(expected(f"a well-formed ledger (campaign {campaign_id}, row {row['idx']})",
                                           "a row with invalid JSON")) from None
            check_row(campaign_id, row["idx"], *parts)
            yield RolloutResult(
                index=row["idx"], seed=row["seed"], conditions=parts[0], record=parts[1], flags=parts[2],
                safe=bool(row["safe"]), reward=row["reward"], length=row["length"], end_reason=row["end_reason"],
                wall_seconds=row["wall_seconds"], error=row["error"], extra=parts[3],
            )

    def add_audit(self, campaign_id: int, checked: list[int], mismatches: list[str]) -> None:
        """Record an audit (``clearance audit``), chained: ``evidence/audits.py``."""
        from clearance.evidence.audits import add_audit

        add_audit(self, campaign_id, checked, mismatches)

    def last_audit(self, campaign_id: int) -> dict[str, Any] | None:
        """The campaign's latest audit, checked: ``evidence/audits.py``."""
        from clearance.evidence.audits import last_audit

        return last_audit(self, campaign_id)

    def count(self, campaign_id: int) -> int:
        return int(self.conn.execute("SELECT COUNT(*) FROM rollouts WHERE campaign_id = ?", (campaign_id,)).fetchone()[0])


