"""The evidence ledger: one SQLite file (WAL) of campaigns and their rollouts.

Every rollout is committed as it arrives, so a campaign killed at any moment loses at
most the rollouts still running. ``(campaign_id, idx)`` is the primary key: a rollout can
never be stored twice. A campaign's identity (controller hash, safety spec, condition
distribution, rule, master seed, domain) is fixed when it is created; resuming checks
every part and refuses on any mismatch, so evidence of two campaigns never mixes.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from clearance._json import json_default
from clearance.errors import InvalidInputError, LedgerError, RuntimeFailure, expected
from clearance.evidence.chain import campaign_digest, row_digest, seal_digest, verify_campaign
from clearance.evidence.keys import KEY_ENV, Key, load_key
from clearance.evidence.migrate import OLDEST_SCHEMA_VERSION, SCHEMA_VERSION, UNVERIFIED, migrate, select_rollouts
from clearance.evidence.records import RolloutResult
from clearance.evidence.shapes import CAMPAIGN_FIELDS, check_campaign, check_row

if TYPE_CHECKING:
    from clearance.stats.rules import PosteriorRule

FORMAT = "clearance-ledger"

_SCHEMA = """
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

#: The parts of a campaign's identity that a resume must match, with their columns.
IDENTITY = {
    "domain": "domain",
    "controller hash": "controller_sha256",
    "safety spec": "spec_json",
    "condition distribution": "conditions_json",
    "decision rule": "rule_json",
    "mode": "mode",
    "master seed": "master_seed",
}


#: The identity's key for the digests its controller was recorded under before (a built-in's).
RECORDED_AS = "controller_recorded_as"


def campaign_identity(domain_ref: str | None, controller: Any, spec: Any, conditions: Any, rule_json: Mapping[str, Any],
                      mode: str, master_seed: int) -> dict[str, Any]:
    """A campaign's identity as :data:`IDENTITY` compares it (``controller`` a ``LoadedController``;
    ``spec`` and ``conditions`` describe themselves)."""
    return {"domain": domain_ref, "controller_sha256": controller.sha256, RECORDED_AS: controller.recorded_as,
            "spec_json": spec.describe(), "conditions_json": conditions.describe(), "rule_json": dict(rule_json),
            "mode": mode, "master_seed": master_seed}


#: Modes of search campaigns (``clearance falsify``, ``estimate``, ``sensitivity``): their
#: operating conditions were chosen by a search, not drawn from G, so they are recorded and
#: audited like any campaign but are never approval evidence.
SEARCH_MODES = ("falsify", "estimate", "sensitivity")


def not_evidence(campaign_id: int, mode: str, what: str) -> LedgerError:
    return LedgerError(expected(f"a validation campaign {what}",
                                f"campaign {campaign_id}, a {mode} search: its conditions were chosen by the "
                                "search, not drawn from G, so its rollouts are no approval evidence"))


#: Lock files this process holds (a second Ledger on the same file here is refused too).
_HELD: set[str] = set()


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def existing_ledger(path: str | Path) -> Path:
    """``path`` as a ledger a read-only command may open; InvalidInputError (exit 2) otherwise."""
    path = Path(path)
    if not path.is_file():
        raise InvalidInputError(expected("an existing ledger file", str(path)))
    return path


def canonical_json(obj: Any) -> str:
    """Key-sorted compact JSON: equal objects, equal text (identity comparisons rely on it)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=json_default)


@dataclass
class Campaign:
    id: int
    domain: str
    controller: dict[str, Any]
    spec: dict[str, Any]
    conditions: dict[str, Any]
    rule: dict[str, Any]
    mode: str
    master_seed: int
    on_error: str
    versions: dict[str, Any]
    status: str
    decision: str | None
    stopping_time: int | None
    summary: dict[str, Any] | None
    created_at: str
    updated_at: str
    #: How its chain is keyed (``evidence/keys.py``): ``verified`` (this user's key: every row,
    #: the seal and the audits carry tags that verify), ``another key`` (keyed, not checkable
    #: here) or ``unkeyed`` (written before keys: only the SHA-256 chain and audit vouch for it).
    keyed: str = "unkeyed"

    @property
    def controller_name(self) -> str:
        return str(self.controller.get("name", "?"))

    @property
    def is_search(self) -> bool:
        """A search campaign: recorded and auditable, never approval evidence."""
        return self.mode in SEARCH_MODES

    def decision_rule(self) -> PosteriorRule:
        """The rule the campaign was decided by, from its recorded ``rule.describe()``."""
        if self.is_search:
            raise not_evidence(self.id, self.mode, "to apply a decision rule to")
        # Imported here: the statistics core loads scipy, which a CLI start need not pay for.
        from clearance.stats.rules import PosteriorRule, rule_from_description

        rule = rule_from_description(self.rule)
        if not isinstance(rule, PosteriorRule):
            raise LedgerError(expected(f"campaign {self.id} decided by a bayes rule or a boundary table", self.rule.get("rule")))
        return rule

    def used(self, results: Iterable[RolloutResult]) -> list[RolloutResult]:
        """The rollouts its decision used: indices below the summary's ``trials`` (rollouts past a
        sequential campaign's stopping time are computed, not used); all of them before the
        campaign has a summary."""
        results = list(results)
        n_used = (self.summary or {}).get("trials") or len(results)
        return [r for r in results if r.index < n_used]


class Ledger:
    """A clearance ledger file. Use as a context manager."""

    def __init__(self, path: str | Path, *, create: bool = True, readonly: bool = False) -> None:
        #: Per campaign: (next seq, digest of the last row), and the campaigns verified this open.
        self._heads: dict[int, tuple[int, str]] = {}
        self._verified: set[int] = set()
        #: This user's key, once a write or a keyed read needs it; per campaign, whether it is keyed with it.
        self._key: Key | None = None
        self.keyed_cache: dict[int, bool] = {}  # filled by evidence/keyed.py
        if str(path) == ":memory:":
            # Evidence kept for this process only (validate without --ledger).
            self.path = Path(":memory:")
            self.conn = sqlite3.connect(":memory:", isolation_level=None)
            self._file: tuple[int, int] | None = None
            self.conn.row_factory = sqlite3.Row
            self.readonly = False
            self._initialize()
            return
        given = Path(path)
        # Locks and checks act on the real file: a symlink to a ledger is that ledger.
        try:
            self.path = given.resolve() if given.is_symlink() else given
        except (RuntimeError, OSError) as exc:  # a symlink loop
            raise LedgerError(expected("a ledger path that leads to a file", f"{given} ({exc.__class__.__name__}: "
                                       f"{getattr(exc, 'strerror', None) or exc})"[:300])) from None
        exists = self.path.exists()
        if exists and not (self.path.is_file() or self.path.is_dir()):
            raise LedgerError(expected("a regular file as the ledger", f"{given} (a FIFO, device or socket)"))
        if not exists and not create:
            raise LedgerError(expected("an existing ledger file", str(self.path)))
        if exists and self.path.is_dir():
            raise LedgerError(expected("a ledger file path", f"{self.path} (a directory)"))
        if exists and self.path.is_file() and self.path.stat().st_size == 0:
            exists = False  # an empty file (e.g. `touch`ed) holds no evidence: start a ledger in it
        if exists:
            self._check_header()
        elif not self.path.parent.exists():
            raise LedgerError(expected("a ledger path in an existing directory", str(self.path)))
        self.readonly = readonly
        if exists and not readonly and self.path.stat().st_nlink > 1:
            # Two names for one file: two processes could each take "its" lock and write at once.
            raise LedgerError(expected("a ledger with one name to write (st_nlink 1)",
                                       f"{given} ({self.path.stat().st_nlink} hard links)"))
        self._lock = None if readonly else self._acquire_write_lock()
        try:
            uri = f"file:{self.path}?mode=ro" if readonly else f"file:{self.path}"
            if readonly and not os.access(self.path.parent, os.W_OK):
                # A read-only medium: SQLite cannot make the -shm it wants for WAL; nothing
                # can change the file there, so it may be read as immutable.
                uri += "&immutable=1"
            self.conn = sqlite3.connect(uri, uri=True, timeout=5.0, isolation_level=None)
            self.conn.row_factory = sqlite3.Row
            if not readonly:
                self.conn.execute("PRAGMA journal_mode=WAL")
                # NORMAL in WAL mode: a committed row survives a killed process (not a power cut).
                self.conn.execute("PRAGMA synchronous=NORMAL")
            self.conn.execute("PRAGMA foreign_keys=ON")
            if exists:
                self._check_format()
            else:
                self._initialize()
            st = self.path.stat()
            self._file = (st.st_dev, st.st_ino)
        except sqlite3.DatabaseError as exc:
            self._release()
            raise LedgerError(expected("a clearance ledger (SQLite)", f"{self.path} ({exc})")) from None
        except LedgerError:
            self._release()
            raise

    # -- set-up
    def _acquire_write_lock(self) -> IO[str]:
        """One writer per ledger: an exclusive lock on ``LEDGER.lock`` for as long as it is open.

        SQLite would let two campaigns interleave their commits; two writers of one ledger
        are always a mistake (a second ``--resume`` of a running campaign would duplicate
        its work), so the second one is refused at once. The lock is a POSIX record lock
        (``lockf``): it belongs to this process only, so forked rollout workers never hold
        it, and it is released when the process dies, however it dies. A set of the paths
        this process holds refuses a second writer inside the same process too.
        """
        import fcntl

        real = self.path.resolve()
        lock_path = real.with_name(real.name + ".lock")
        key = str(lock_path)
        if key in _HELD:
            raise LedgerError(expected("a ledger no other writer has open", f"{self.path} (open in this process)"))
        try:
            fh = open(lock_path, "a")
        except OSError as exc:
            raise LedgerError(expected("a writable ledger directory", f"{lock_path.parent} ({exc.__class__.__name__})")) from None
        try:
            fcntl.lockf(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise LedgerError(expected("a ledger no other process is writing", f"{self.path} (locked by another "
                                       "clearance process)")) from None
        _HELD.add(key)
        self._lock_key = key
        return fh

    def _release(self) -> None:
        lock = getattr(self, "_lock", None)
        if lock is not None:
            lock.close()
            self._lock = None
            _HELD.discard(getattr(self, "_lock_key", ""))

    def _check_header(self) -> None:
        try:
            with open(self.path, "rb") as fh:
                head = fh.read(16)
        except OSError as exc:
            raise LedgerError(expected("a readable ledger file", f"{self.path} ({exc.__class__.__name__})")) from None
        if head != b"SQLite format 3\x00":
            raise LedgerError(expected("a clearance ledger (SQLite file)", f"{self.path} (not SQLite)"))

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
                verify_campaign(self, self._campaign(row))
            self._verified.add(campaign_id)

    def _initialize(self) -> None:
        try:
            with self.conn:
                self.conn.executescript(_SCHEMA)
                self.conn.execute("INSERT OR REPLACE INTO meta VALUES ('format', ?), ('schema_version', ?)",
                                  (FORMAT, str(SCHEMA_VERSION)))
        except sqlite3.OperationalError as exc:
            raise LedgerError(expected("a writable ledger path", f"{self.path} ({exc})")) from None

    def _check_format(self) -> None:
        try:
            row = self._format_row()
        except sqlite3.OperationalError as exc:
            if "no such table" in str(exc):  # an SQLite file without our tables: another kind
                row = None
            else:
                # Busy or momentarily unopenable (a WAL another process is just checkpointing):
                # once more after a pause, then say what it was — not "a file of another kind".
                time.sleep(0.5)
                try:
                    row = self._format_row()
                except sqlite3.OperationalError as again:
                    raise LedgerError(expected("a readable ledger", f"{self.path} ({again})")) from None
        except sqlite3.DatabaseError:
            row = None
        if row is None and not self.readonly and self._holds_nothing():
            # A creation that was interrupted (a signal, a full disk) before the schema was
            # committed left an SQLite file with no tables: no evidence in it, start afresh.
            self._initialize()
            return
        if row is None or row[0] != FORMAT:
            raise LedgerError(expected("a clearance ledger", f"{self.path} (an SQLite file of another kind)"))
        version = self.conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        try:
            self.schema_version = int(version[0]) if version else None
        except ValueError:
            self.schema_version = None
        if self.schema_version is None or not OLDEST_SCHEMA_VERSION <= self.schema_version <= SCHEMA_VERSION:
            raise LedgerError(expected(f"ledger schema version {OLDEST_SCHEMA_VERSION} … {SCHEMA_VERSION}",
                                       version[0] if version else None))
        check = self.conn.execute("PRAGMA quick_check").fetchone()[0]
        if check != "ok":
            raise LedgerError(expected("an intact ledger", f"{self.path} (integrity check: {check})"))
        tables = {r[0] for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        missing = sorted({"meta", "campaigns", "rollouts"} - tables)
        if missing:
            raise LedgerError(expected("a ledger with its tables (meta, campaigns, rollouts)",
                                       f"{self.path} without {', '.join(missing)}"))
        if self.schema_version < SCHEMA_VERSION and not self.readonly:
            for c in self.campaigns():  # every old row is checked before it is migrated
                self.verify(c.id)
            migrate(self)

    def _format_row(self) -> sqlite3.Row | None:
        row: sqlite3.Row | None = self.conn.execute("SELECT value FROM meta WHERE key = 'format'").fetchone()
        return row

    def _holds_nothing(self) -> bool:
        try:
            return self.conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0] == 0
        except sqlite3.DatabaseError:
            return False

    def check_still_in_place(self) -> None:
        """Refuse (exit 4) when the ledger's path no longer names the file this ledger writes: it
        was removed or replaced while the campaign ran, and a verdict would name evidence that no
        longer exists where the user will look for it."""
        if self._file is None:  # in memory
            return
        try:
            st = self.path.stat()
            here = (st.st_dev, st.st_ino)
        except OSError:
            here = None
        if here != self._file:
            raise RuntimeFailure(expected(f"the ledger {self.path} in place to the end of the campaign",
                                          "it was removed or replaced while the campaign ran: no verdict"))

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
        now = _now()
        cur = self.conn.execute(
            "INSERT INTO campaigns (created_at, updated_at, domain, controller_name, controller_sha256, "
            "controller_json, spec_json, conditions_json, rule_json, mode, master_seed, on_error, versions_json, "
            "status) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'running')",
            (now, now, domain, controller["name"], controller["sha256"], canonical_json(controller),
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
        return self._shown(row)

    def campaigns(self) -> list[Campaign]:
        rows = self.conn.execute("SELECT * FROM campaigns ORDER BY id").fetchall()
        for r in rows:
            self.verify(r["id"])
        return [self._shown(r) for r in rows]

    def _shown(self, row: sqlite3.Row) -> Campaign:
        """A verified campaign as readers see it: one of an unchained (schema-1) ledger, read
        without migrating, is unverified as a migrated one would be."""
        campaign = self._campaign(row)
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

    @staticmethod
    def _campaign(row: sqlite3.Row) -> Campaign:
        try:
            return Ledger._parse_campaign(row)
        except LedgerError:  # a malformed field, named (evidence/shapes.py)
            raise
        except (TypeError, ValueError, RecursionError):
            raise LedgerError(expected(f"an untampered ledger (campaign {row['id']})",
                                       "a campaign row with invalid JSON")) from None

    @staticmethod
    def _parse_campaign(row: sqlite3.Row) -> Campaign:
        fields = {name: json.loads(row[f"{name}_json"]) for name in CAMPAIGN_FIELDS}
        summary = json.loads(row["summary_json"]) if row["summary_json"] else None
        check_campaign(row["id"], fields, row["master_seed"], summary)
        return Campaign(
            id=row["id"], domain=row["domain"], mode=row["mode"], master_seed=row["master_seed"],
            on_error=row["on_error"], status=row["status"], decision=row["decision"],
            stopping_time=row["stopping_time"], summary=summary, created_at=row["created_at"],
            updated_at=row["updated_at"], **fields,
        )

    def find_resumable(self, identity: Mapping[str, Any], campaign_id: int | None = None, *,
                       accept_unkeyed: bool = False) -> Campaign:
        """The campaign to resume; refuses with the first part of the identity that differs, and
        (unless ``accept_unkeyed``) a campaign whose rows this user's key cannot authenticate:
        a forger who recomputed the unkeyed chain must not get evidence built on."""
        row = (self.conn.execute("SELECT * FROM campaigns ORDER BY id DESC LIMIT 1").fetchone()
               if campaign_id is None else
               self.conn.execute("SELECT * FROM campaigns WHERE id = ?", (int(campaign_id),)).fetchone())
        if row is None:
            what = "a campaign to resume" if campaign_id is None else f"campaign {campaign_id} to resume"
            raise LedgerError(expected(f"{what} in {self.path}", "none"))
        self.verify(row["id"])
        if row["mode"] in SEARCH_MODES:
            raise not_evidence(row["id"], row["mode"], "to resume")
        if self._shown(row).status == UNVERIFIED:
            raise LedgerError(expected(
                f"a verified campaign to resume (campaign {row['id']} of {self.path} came from an unchained, "
                f"schema-1 ledger: `clearance audit {self.path} --campaign {row['id']} --all` verifies it)",
                "an unverified one"))
        difference = _first_difference(row, identity)
        if difference is not None:
            label, want, have = difference
            raise LedgerError(expected(f"the same {label} as campaign {row['id']} to resume it",
                                       f"a different one ({_short(want)} vs {_short(have)})"))
        shown = self._shown(row)
        if shown.keyed != "verified" and not accept_unkeyed:
            raise LedgerError(expected(
                f"a campaign keyed with this user's key to resume (campaign {row['id']} of {self.path} is "
                f"{shown.keyed}: its rows cannot be authenticated here; {KEY_ENV} names the key it was written "
                "with, `clearance audit` re-simulates it, or start a new campaign)", shown.keyed))
        return shown

    def find_matching(self, identity: Mapping[str, Any], *, accept_unkeyed: bool = False) -> Campaign | None:
        """The newest campaign whose whole identity equals ``identity``, if any (for incremental studies
        and selections); one this user's key cannot authenticate only with ``accept_unkeyed``."""
        for row in self.conn.execute("SELECT * FROM campaigns ORDER BY id DESC").fetchall():
            if row["mode"] not in SEARCH_MODES and _first_difference(row, identity) is None:
                self.verify(row["id"])
                campaign = self._shown(row)
                authentic = campaign.keyed == "verified" or accept_unkeyed
                if campaign.status != UNVERIFIED and authentic:  # unverified evidence is never built on
                    return campaign
        return None

    def find_search(self, identity: Mapping[str, Any]) -> Campaign | None:
        """The newest finished search campaign whose whole identity equals ``identity``."""
        for row in self.conn.execute("SELECT * FROM campaigns WHERE status = 'searched' ORDER BY id DESC").fetchall():
            if row["mode"] in SEARCH_MODES and _first_difference(row, identity) is None:
                self.verify(row["id"])
                return self._shown(row)
        return None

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
            (status, decision, stopping_time, summary_json, _now(), seal, tag, campaign_id),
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


def _first_difference(row: sqlite3.Row, identity: Mapping[str, Any]) -> tuple[str, Any, Any] | None:
    """(label, wanted, stored) for the first part of a campaign's identity that differs, or None."""
    for label, column in IDENTITY.items():
        want = canonical_json(identity[column]) if column.endswith("_json") else identity[column]
        # A built-in recorded before it declared its identity: the same controller (recorded_identities.py).
        also = identity.get(RECORDED_AS, ()) if column == "controller_sha256" else ()
        if row[column] != want and row[column] not in also:
            return label, want, row[column]
    return None


def _short(text: object, n: int = 60) -> str:
    s = str(text)
    return s if len(s) <= n else s[: n - 1] + "…"
