"""A signed verdict: an in-toto Statement about an approved campaign, in a DSSE envelope signed
with Ed25519 (``clearance attest``), and its check by someone who did not run it
(``clearance verify``): signature, subject files, the ledger it names, and optionally a
re-simulation of a sample of its rows.

Subject: the controller's files with their SHA-256 (found again and checked against the
campaign's recorded identity, ``policies/subject.py``); a built-in or ``module:callable``
controller, which is no set of files, is named by its identity digest. Predicate: the decision
and its evidence (n, S, q, 1 − q), the rule, spec, conditions, domain, seeds, software versions,
and the ledger's campaign digest and seal (which bind the decision to the rows' chain).
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from clearance.errors import InvalidInputError, LedgerError, VerificationFailed, expected
from clearance.evidence.signing import SigningKey, VerifyKey, open_envelope, seal_envelope
from clearance.policies.base import sha256_file
from clearance.runs.approved import ApprovedCampaign, read_approved

__all__ = ["PREDICATE_TYPE", "STATEMENT_TYPE", "Attestation", "Verification", "attest", "verify"]

STATEMENT_TYPE = "https://in-toto.io/Statement/v1"
PREDICATE_TYPE = "https://clearance.dev/attestation/verdict/v1"


def _subject(approved: ApprovedCampaign) -> tuple[list[dict[str, Any]], str]:
    from clearance.policies.subject import recorded_files

    controller = approved.campaign.controller
    files = recorded_files(controller)
    if files is None:
        return [{"name": f"clearance-controller:{controller.get('spec')}", "digest": {"sha256": controller["sha256"]}}], \
            "identity"
    return [{"name": str(f), "digest": {"sha256": sha256_file(f)}} for f in files], "files"


def statement(approved: ApprovedCampaign) -> dict[str, Any]:
    c = approved.campaign
    subject, kind = _subject(approved)
    post = approved.posterior
    from clearance import __version__

    predicate = {
        "decision": c.decision, "trials": approved.trials, "successes": approved.successes,
        "stopping_time": c.stopping_time, "p0": approved.p0,
        "approval_probability": post.approval_probability(approved.p0),
        "false_approval_risk": post.false_approval_risk(approved.p0),
        "rule": c.rule, "spec": c.spec, "conditions": c.conditions, "domain": c.domain, "mode": c.mode,
        "master_seed": c.master_seed, "seeds": "numpy SeedSequence(master_seed).spawn, one child per rollout index",
        "controller": c.controller, "subject_kind": kind, "versions": c.versions,
        "ledger": {"path": str(approved.ledger), "campaign_id": c.id, "campaign_digest": approved.campaign_digest,
                   "seal": approved.seal, "keyed": c.keyed},
        "attested_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "attested_by": f"clearance {__version__}",
    }
    return {"_type": STATEMENT_TYPE, "subject": subject, "predicateType": PREDICATE_TYPE, "predicate": predicate}


@dataclass(frozen=True)
class Attestation:
    out: Path
    campaign: str
    subject: list[dict[str, Any]]
    key_id: str


def attest(ref: str | Path, out: Path, *, key: str | Path | None = None) -> Attestation:
    """Sign the verdict of an approved, verified, keyed campaign into ``out``.

    Raises:
        LedgerError: not approved, unverified, a search, or its chain not keyed with this user's key.
        ControllerLoadError: the controller's files are gone or not those the campaign validated.
    """
    signing = SigningKey.read(key)  # before any work: a missing key is said first
    approved = read_approved(ref, purpose="attest")
    if approved.campaign.keyed != "verified":
        raise LedgerError(expected("a campaign whose chain is keyed with your ledger key (a signature vouches for "
                                   "rows only the key holder could write)",
                                   f"campaign {approved.campaign.id}: {approved.campaign.keyed} (a full clean "
                                   "clearance audit --all keys an unkeyed one)"))
    body = statement(approved)
    envelope = seal_envelope(body, signing)
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(json.dumps(envelope, indent=1) + "\n")
    tmp.replace(out)
    return Attestation(out, approved.ref, body["subject"], signing.verify_key.id)


@dataclass(frozen=True)
class Verification:
    statement: dict[str, Any]
    key_id: str
    #: Subject files checked (name → sha256), or empty for an identity-only subject.
    subject_files: dict[str, str]
    #: Rows re-simulated (none unless asked) and whether the ledger named is the one attested.
    resimulated: int = 0
    ledger_checked: bool = False

    @property
    def predicate(self) -> dict[str, Any]:
        return dict(self.statement.get("predicate") or {})


def _read_envelope(path: Path) -> Any:
    if not path.is_file():
        raise InvalidInputError(expected("an attestation file", str(path)))
    if path.stat().st_size > 16 * 1024 * 1024:
        raise VerificationFailed(expected("an attestation of ≤ 16 MiB", f"{path.stat().st_size} bytes"))
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise VerificationFailed(expected("an attestation in JSON (a DSSE envelope)", f"{path} (not JSON)")) from None


def _check_subject(body: dict[str, Any], base: Path) -> dict[str, str]:
    subject = body.get("subject")
    if body.get("_type") != STATEMENT_TYPE or body.get("predicateType") != PREDICATE_TYPE or not isinstance(subject, list):
        raise VerificationFailed(expected(f"an in-toto statement of {PREDICATE_TYPE}", str(body.get("predicateType"))))
    if (body.get("predicate") or {}).get("subject_kind") != "files":
        return {}
    checked: dict[str, str] = {}
    for item in subject:
        name, digest = str(item.get("name")), (item.get("digest") or {}).get("sha256")
        path = base / name
        if not path.is_file():
            raise VerificationFailed(expected(f"the subject file {name}", f"nothing at {path}"))
        got = sha256_file(path)
        if got != digest:
            raise VerificationFailed(expected(f"{name} with SHA-256 {str(digest)[:16]}… (as attested)",
                                              f"{got[:16]}… (the file changed)"))
        checked[name] = got
    return checked


def verify(path: Path, public_key: str | Path, *, subject_dir: Path | None = None, ledger: Path | None = None,
           resimulate: int = 0, workers: int | None = None) -> Verification:
    """Check an attestation: the signature by ``public_key``, every subject file (under
    ``subject_dir``, default the current directory), and with ``resimulate`` > 0 the ledger it
    names (``ledger`` to say where it is now): the same campaign digest and seal, and ``resimulate``
    random rows re-simulated clean.

    Raises:
        VerificationFailed: any check fails (exit 1).
    """
    key = VerifyKey.read(public_key)
    body = open_envelope(_read_envelope(path), key)
    files = _check_subject(body, subject_dir or Path.cwd())
    result = Verification(body, key.id, files)
    if resimulate <= 0 and ledger is None:
        return result
    return _check_ledger(result, ledger, resimulate, workers)


def _check_ledger(result: Verification, ledger: Path | None, resimulate: int, workers: int | None) -> Verification:
    from clearance.audit import audit_ledger

    named = result.predicate.get("ledger") or {}
    path = ledger or Path(str(named.get("path")))
    cid = int(named.get("campaign_id", 0))
    try:
        approved = read_approved(f"{path}:{cid}", purpose="verify an attestation against")
    except InvalidInputError as exc:  # missing, not a ledger, tampered, no longer approved
        raise VerificationFailed(f"the attested ledger does not hold: {exc}") from None
    if (approved.campaign_digest, approved.seal) != (named.get("campaign_digest"), named.get("seal")):
        raise VerificationFailed(expected("the ledger campaign the attestation names (its digest and seal)",
                                          f"{path}:{cid}, another campaign or one changed since"))
    checked = 0
    if resimulate > 0:
        audit = audit_ledger(path, campaign_id=cid, sample=resimulate, workers=workers)
        if not audit.clean:
            raise VerificationFailed(expected("rows that re-simulate to what was recorded",
                                              f"{len(audit.mismatches)} mismatches, first: {audit.mismatches[0]}"))
        checked = len(audit.checked)
    return Verification(result.statement, result.key_id, result.subject_files, checked, True)
