"""``clearance keygen``, ``attest`` and ``verify``: a signed verdict a pipeline can check.

Exit codes: ``verify`` 0 when every check holds, 1 when one does not (a changed byte, file or
key: do not deploy), 2 bad input; ``attest`` and ``keygen`` 0, or 2 when refused.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from clearance.cli.common import add_json_option, bounded_int, check_output_beside_ledger, console, emit, escape


def cmd_keygen(args: argparse.Namespace) -> int:
    from clearance.evidence.signing import generate_keys, signing_key_path

    private, public = generate_keys(Path(args.out) if args.out else signing_key_path(), force=args.force)

    def table() -> None:
        out = console()
        out.print(f"private key → {escape(str(private))} (mode 600: keep it; it signs verdicts)", highlight=False)
        out.print(f"public key  → {escape(str(public))} (give it to whoever verifies)", highlight=False)

    emit(args, {"private_key": str(private), "public_key": str(public)}, table)
    return 0


def cmd_attest(args: argparse.Namespace) -> int:
    from clearance.evidence.refs import CampaignRef
    from clearance.runs.attest import attest

    ref = CampaignRef.parse(args.campaign)
    out = Path(args.out) if args.out else ref.ledger.with_name(f"{ref.ledger.name}.campaign-{_id(ref)}.intoto.json")
    check_output_beside_ledger(out, ref.ledger, args.force, "attestation")
    made = attest(args.campaign, out, key=args.key)

    def table() -> None:
        c = console()
        c.print(f"ATTESTED  the approval of {escape(made.campaign)}, signed by {made.key_id[:23]}…", highlight=False)
        for s in made.subject:
            c.print(f"  subject {escape(s['name'])}  sha256 {s['digest']['sha256']}", highlight=False)
        c.print(f"attestation → {escape(str(made.out))}", highlight=False)

    emit(args, {"attestation": str(made.out), "campaign": made.campaign, "subject": made.subject,
                "key_id": made.key_id, "decision": "approve"}, table)
    return 0


def _id(ref: object) -> int:
    """The campaign ``LEDGER[:ID]`` names (the newest without an id)."""
    from clearance.evidence.ledger import Ledger
    from clearance.evidence.store import existing_ledger

    given = getattr(ref, "campaign_id", None)
    if given is not None:
        return int(given)
    with Ledger(existing_ledger(getattr(ref, "ledger")), create=False, readonly=True) as ledger:
        return ledger.campaign().id


def cmd_verify(args: argparse.Namespace) -> int:
    from clearance.runs.attest import verify

    got = verify(Path(args.attestation), args.public_key, subject_dir=Path(args.subject_dir) if args.subject_dir else None,
                 ledger=Path(args.ledger) if args.ledger else None, resimulate=args.resimulate, workers=args.workers)
    p = got.predicate
    controller = (p.get("controller") or {}).get("name", "?")

    def table() -> None:
        c = console()
        c.print(f"VERIFIED  {str(p.get('decision')).upper()} of {escape(str(controller))}: n = {p.get('trials')}, "
                f"S = {p.get('successes')}, P(p ≥ {p.get('p0')}) = {p.get('approval_probability'):.4f}; signed by "
                f"{got.key_id[:23]}…", highlight=False)
        c.print(f"  subject: {len(got.subject_files)} files match" if got.subject_files
                else "  subject: the controller's identity digest (a built-in or module controller: no files)",
                highlight=False)
        if got.ledger_checked:
            c.print(f"  ledger: the attested campaign, unchanged; {got.resimulated} rows re-simulated clean",
                    highlight=False)

    emit(args, {"verified": True, "key_id": got.key_id, "subject_files": got.subject_files,
                "decision": p.get("decision"), "trials": p.get("trials"), "successes": p.get("successes"),
                "approval_probability": p.get("approval_probability"), "resimulated": got.resimulated,
                "ledger_checked": got.ledger_checked, "predicate": p}, table)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("keygen", help="make the Ed25519 key pair that signs verdicts (clearance attest)")
    p.add_argument("--out", default=None, help="the private key's path (default ~/.config/clearance/signing-key or "
                                              "$CLEARANCE_SIGNING_KEY; the public key is PATH.pub)")
    p.add_argument("--force", action="store_true", help="replace an existing key pair (the old key is lost)")
    add_json_option(p)
    p.set_defaults(func=cmd_keygen)
    p = sub.add_parser("attest", help="sign an approved campaign's verdict: an in-toto statement in a DSSE "
                                      "envelope (Ed25519)")
    p.add_argument("campaign", metavar="LEDGER[:ID]", help="the approved campaign (newest if no :ID)")
    p.add_argument("--key", default=None, help="the private key (default: clearance keygen's)")
    p.add_argument("--out", default=None, help="the attestation file (default LEDGER.campaign-ID.intoto.json)")
    p.add_argument("--force", action="store_true", help="replace an existing attestation file")
    add_json_option(p)
    p.set_defaults(func=cmd_attest)
    p = sub.add_parser("verify", help="check a signed verdict: signature, controller files, optionally the ledger "
                                      "and re-simulated rows; exit 1 when any check fails")
    p.add_argument("attestation", metavar="ATTESTATION")
    p.add_argument("--public-key", required=True, help="the signer's public key (PEM)")
    p.add_argument("--subject-dir", default=None, help="where the subject files' names are relative to (default .)")
    p.add_argument("--ledger", default=None, help="the attested ledger, where it is now (checked: same campaign)")
    p.add_argument("--resimulate", type=bounded_int(0, 100_000), default=0, metavar="K",
                   help="re-simulate K random rows of the attested campaign (needs the ledger; default 0)")
    p.add_argument("--workers", type=bounded_int(1, 1024), default=None, help="worker processes for --resimulate")
    add_json_option(p)
    p.set_defaults(func=cmd_verify)
