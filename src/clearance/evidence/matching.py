"""Which campaign a command builds on: the one to resume, the newest that matches an identity
(an incremental study, a selection), a finished search to reuse — each only when every part of
its identity matches, and never one whose evidence cannot be authenticated or verified here."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from clearance.errors import LedgerError, expected
from clearance.evidence.campaigns import SEARCH_MODES, Campaign, not_evidence, parse_campaign
from clearance.evidence.codec import canonical_json
from clearance.evidence.keys import KEY_ENV
from clearance.evidence.migrate import UNVERIFIED

if TYPE_CHECKING:
    from clearance.evidence.ledger import Ledger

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


def find_resumable(ledger: Ledger, identity: Mapping[str, Any], campaign_id: int | None = None, *,
                   accept_unkeyed: bool = False) -> Campaign:
    """The campaign to resume; refuses with the first part of the identity that differs, and
    (unless ``accept_unkeyed``) a campaign whose rows this user's key cannot authenticate:
    a forger who recomputed the unkeyed chain must not get evidence built on."""
    row = (ledger.conn.execute("SELECT * FROM campaigns ORDER BY id DESC LIMIT 1").fetchone()
           if campaign_id is None else
           ledger.conn.execute("SELECT * FROM campaigns WHERE id = ?", (int(campaign_id),)).fetchone())
    if row is None:
        what = "a campaign to resume" if campaign_id is None else f"campaign {campaign_id} to resume"
        raise LedgerError(expected(f"{what} in {ledger.path}", "none"))
    ledger.verify(row["id"])
    if row["mode"] in SEARCH_MODES:
        raise not_evidence(row["id"], row["mode"], "to resume")
    if ledger.shown(row).status == UNVERIFIED:
        raise LedgerError(expected(
            f"a verified campaign to resume (campaign {row['id']} of {ledger.path} came from an unchained, "
            f"schema-1 ledger: `clearance audit {ledger.path} --campaign {row['id']} --all` verifies it)",
            "an unverified one"))
    difference = first_difference(row, identity)
    if difference is not None:
        label, want, have = difference
        raise LedgerError(expected(f"the same {label} as campaign {row['id']} to resume it",
                                   f"a different one ({_difference(want, have)})"))
    shown = ledger.shown(row)
    if shown.keyed != "verified" and not accept_unkeyed:
        raise LedgerError(expected(
            f"a campaign keyed with this user's key to resume (campaign {row['id']} of {ledger.path} is "
            f"{shown.keyed}: its rows cannot be authenticated here; {KEY_ENV} names the key it was written "
            "with, `clearance audit` re-simulates it, or start a new campaign)", shown.keyed))
    return shown


def find_matching(ledger: Ledger, identity: Mapping[str, Any], *, accept_unkeyed: bool = False) -> Campaign | None:
    """The newest campaign whose whole identity equals ``identity``, if any (for incremental studies
    and selections); one this user's key cannot authenticate only with ``accept_unkeyed``."""
    for row in ledger.conn.execute("SELECT * FROM campaigns ORDER BY id DESC").fetchall():
        if row["mode"] not in SEARCH_MODES and first_difference(row, identity) is None:
            ledger.verify(row["id"])
            campaign = ledger.shown(row)
            authentic = campaign.keyed == "verified" or accept_unkeyed
            if campaign.status != UNVERIFIED and authentic:  # unverified evidence is never built on
                return campaign
    return None


def find_search(ledger: Ledger, identity: Mapping[str, Any]) -> Campaign | None:
    """The newest finished search campaign whose whole identity equals ``identity``."""
    for row in ledger.conn.execute("SELECT * FROM campaigns WHERE status = 'searched' ORDER BY id DESC").fetchall():
        if row["mode"] in SEARCH_MODES and first_difference(row, identity) is None:
            ledger.verify(row["id"])
            return ledger.shown(row)
    return None


def find_beside(ledger: Ledger, mode: str, campaign: Campaign) -> Campaign | None:
    """The newest finished ``mode`` search of ``campaign``'s controller, conditions and spec (what
    a validation campaign's report shows beside its evidence). Only that one is verified: a
    report of one campaign must not verify every chain of a study's ledger to find it."""
    for row in ledger.conn.execute("SELECT * FROM campaigns WHERE status = 'searched' AND mode = ? ORDER BY id DESC",
                                   (mode,)).fetchall():
        other = parse_campaign(row)
        if (other.controller.get("sha256") == campaign.controller.get("sha256")
                and other.conditions == campaign.conditions and other.spec == campaign.spec):
            ledger.verify(row["id"])
            return ledger.shown(row)
    return None


def first_difference(row: sqlite3.Row, identity: Mapping[str, Any]) -> tuple[str, Any, Any] | None:
    """(label, wanted, stored) for the first part of a campaign's identity that differs, or None."""
    for label, column in IDENTITY.items():
        want = canonical_json(identity[column]) if column.endswith("_json") else identity[column]
        # A built-in recorded before it declared its identity: the same controller (recorded_identities.py).
        also = identity.get(RECORDED_AS, ()) if column == "controller_sha256" else ()
        if row[column] != want and row[column] not in also:
            return label, want, row[column]
    return None


def _difference(want: Any, have: Any) -> str:
    """What differs, in a few words: for two JSON objects, the first key whose value differs
    (``regimes {…} vs absent``), else both values shortened."""
    try:
        a, b = (json.loads(v) if isinstance(v, str) else v for v in (want, have))
    except ValueError:
        a, b = want, have
    if isinstance(a, dict) and isinstance(b, dict):
        keys = sorted(k for k in a.keys() | b.keys() if a.get(k, _ABSENT) != b.get(k, _ABSENT))
        if keys:
            k = keys[0]
            return f"{k} {_short(a.get(k, 'absent'), 40)} here vs {_short(b.get(k, 'absent'), 40)} recorded"
    return f"{_short(want)} vs {_short(have)}"


_ABSENT = object()


def _short(text: object, n: int = 60) -> str:
    s = str(text)
    return s if len(s) <= n else s[: n - 1] + "…"
