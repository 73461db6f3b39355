"""Signed verdicts as a pipeline meets them: ``keygen``, ``attest`` on an approved campaign whose
controller is a set of files, ``verify`` with only the public key — and every way it must fail."""

import base64
import hashlib
import json
import os

import numpy as np
import pytest

from tests.cli.helpers import assert_matches_output_schema, assert_one_line_error, run_cli, run_json


def _policy(folder):
    """An exported policy (clearance-mlp) for the calibration domain: one observation, one action."""
    folder.mkdir()
    meta = {"format": "clearance-mlp", "version": 1, "name": "tiny", "observation_dim": 1, "action_dim": 1,
            "layers": [{"weight": "w0", "bias": "b0", "activation": "identity"}], "output": "clip",
            "action_low": [-1.0], "action_high": [1.0]}
    (folder / "policy.json").write_text(json.dumps(meta))
    np.savez(folder / "policy.npz", w0=np.ones((1, 1), np.float32), b0=np.zeros(1, np.float32))
    return folder


@pytest.fixture
def keys(tmp_path):
    code, out = run_json("keygen", "--out", str(tmp_path / "keys" / "signer"))
    assert code == 0
    assert_matches_output_schema(out)
    return tmp_path / "keys" / "signer", tmp_path / "keys" / "signer.pub"


@pytest.fixture
def approved(tmp_path):
    policy = _policy(tmp_path / "tiny")
    ledger = tmp_path / "l.db"
    proc = run_cli("validate", "--domain", "calibration", "--controller", "tiny", "--conditions", "p0.99",
                   "--ledger", str(ledger), "--workers", "1", "-q", cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    return ledger, policy


def _attest(tmp_path, ledger, private, *more):
    out = tmp_path / "verdict.intoto.json"
    code, got = run_json("attest", str(ledger), "--key", str(private), "--out", str(out), *more, cwd=str(tmp_path))
    return code, got, out


def test_a_signed_verdict_verifies_with_the_public_key_alone(tmp_path, keys, approved):
    private, public = keys
    ledger, policy = approved
    code, made, out = _attest(tmp_path, ledger, private)
    assert code == 0, made
    assert_matches_output_schema(made)
    envelope = json.loads(out.read_text())
    assert envelope["payloadType"] == "application/vnd.in-toto+json"
    statement = json.loads(base64.b64decode(envelope["payload"]))
    assert statement["_type"] == "https://in-toto.io/Statement/v1"
    # The subject is the controller's files, with the SHA-256 sha256sum prints.
    subject = {s["name"]: s["digest"]["sha256"] for s in statement["subject"]}
    assert subject == {f"tiny/{n}": hashlib.sha256((policy / n).read_bytes()).hexdigest()
                       for n in ("policy.json", "policy.npz")}
    p = statement["predicate"]
    assert (p["decision"], p["p0"], p["master_seed"]) == ("approve", 0.95, 0)
    assert p["trials"] >= 30 and p["approval_probability"] >= 0.95 and p["ledger"]["campaign_id"] == 1
    code, got = run_json("verify", str(out), "--public-key", str(public), cwd=str(tmp_path))
    assert code == 0 and got["verified"] and len(got["subject_files"]) == 2
    assert_matches_output_schema(got)
    code, got = run_json("verify", str(out), "--public-key", str(public), "--resimulate", "5", "--workers", "1",
                         cwd=str(tmp_path))
    assert code == 0 and got["resimulated"] == 5 and got["ledger_checked"]
    # The private key is in neither the attestation nor the ledger.
    secret = private.read_bytes().splitlines()[1]
    assert secret not in out.read_bytes() and secret not in ledger.read_bytes()
    assert os.stat(private).st_mode & 0o777 == 0o600


def _flip(path, at):
    data = bytearray(path.read_bytes())
    data[at] ^= 0x01
    path.write_bytes(bytes(data))


def test_verify_fails_on_a_changed_byte_file_or_key(tmp_path, keys, approved):
    private, public = keys
    ledger, policy = approved
    _, _, out = _attest(tmp_path, ledger, private)
    original = out.read_bytes()
    envelope = json.loads(original)
    # A byte of the statement changed (re-encoded so that it is still base64 and JSON).
    body = bytearray(base64.b64decode(envelope["payload"]))
    body[body.index(b'"approve"') + 1] ^= 0x20  # "approve" -> "Approve"
    out.write_text(json.dumps({**envelope, "payload": base64.b64encode(bytes(body)).decode()}))
    assert_one_line_error(run_cli("verify", str(out), "--public-key", str(public), cwd=str(tmp_path)), 1, "signature")
    # A byte of the signature changed.
    sig = bytearray(base64.b64decode(envelope["signatures"][0]["sig"]))
    sig[5] ^= 0x01
    out.write_text(json.dumps({**envelope, "signatures": [{"keyid": "x", "sig": base64.b64encode(bytes(sig)).decode()}]}))
    assert_one_line_error(run_cli("verify", str(out), "--public-key", str(public), cwd=str(tmp_path)), 1, "signature")
    # Any raw byte of the file changed: never exit 0.
    for at in (10, len(original) // 2, len(original) - 5):
        out.write_bytes(original)
        _flip(out, at)
        assert run_cli("verify", str(out), "--public-key", str(public), cwd=str(tmp_path)).returncode == 1, at
    out.write_bytes(original)
    # Another key.
    run_json("keygen", "--out", str(tmp_path / "other"))
    assert_one_line_error(run_cli("verify", str(out), "--public-key", str(tmp_path / "other.pub"), cwd=str(tmp_path)),
                          1, "another key")
    # A changed controller file.
    _flip(policy / "policy.npz", 100)
    assert_one_line_error(run_cli("verify", str(out), "--public-key", str(public), cwd=str(tmp_path)), 1,
                          "policy.npz", "changed")
    # A private key where a public one is expected, and a missing file, are bad input.
    assert_one_line_error(run_cli("verify", str(out), "--public-key", str(private)), 2, "public key")
    assert_one_line_error(run_cli("verify", str(tmp_path / "none"), "--public-key", str(public)), 2, "attestation")


def test_verify_checks_the_ledger_it_names(tmp_path, keys, approved):
    private, public = keys
    ledger, _ = approved
    _, _, out = _attest(tmp_path, ledger, private)
    moved = tmp_path / "moved.db"
    ledger.rename(moved)
    proc = run_cli("verify", str(out), "--public-key", str(public), "--resimulate", "2", cwd=str(tmp_path))
    assert_one_line_error(proc, 1, "ledger")
    code, got = run_json("verify", str(out), "--public-key", str(public), "--ledger", str(moved), cwd=str(tmp_path))
    assert code == 0 and got["ledger_checked"]
    # A second campaign in a ledger at that path is not the attested one.
    other = tmp_path / "other"
    other.mkdir()
    proc = run_cli("validate", "--domain", "calibration", "--controller", "candidate-2", "--conditions", "p0.99",
                   "--ledger", str(other / "l.db"), "--workers", "1", "-q")
    assert proc.returncode == 0
    assert_one_line_error(run_cli("verify", str(out), "--public-key", str(public), "--ledger", str(other / "l.db"),
                                  cwd=str(tmp_path)), 1, "changed since")


def test_attest_refuses_what_is_no_approval_to_vouch_for(tmp_path, keys, approved):
    private, _ = keys
    ledger, policy = approved
    rejected = tmp_path / "rej.db"
    assert run_cli("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", "p0.90",
                   "--ledger", str(rejected), "--workers", "1", "-q").returncode == 1
    assert_one_line_error(run_cli("attest", str(rejected), "--key", str(private)), 2, "an approved campaign", "reject")
    search = tmp_path / "search.db"
    (tmp_path / "spread.toml").write_text('base = "p0.95"\n[conditions]\ncapability = {uniform = [0.9, 1.0]}\n')
    run_cli("falsify", "--domain", "calibration", "--controller", "candidate-1", "--conditions",
            str(tmp_path / "spread.toml"), "--budget", "20", "--ledger", str(search), "--workers", "1", "-q")
    assert_one_line_error(run_cli("attest", str(search), "--key", str(private)), 2, "no approval evidence")
    # Keyed with another user's ledger key: not a chain this signer can vouch for.
    other_key = tmp_path / "other-ledger-key"
    proc = run_cli("attest", str(ledger), "--key", str(private), "--out", str(tmp_path / "a.json"), cwd=str(tmp_path),
                   env={"CLEARANCE_KEY_FILE": str(other_key)})
    assert_one_line_error(proc, 2, "another key")
    # The controller's files changed since the campaign: not what was validated.
    _flip(policy / "policy.json", 3)
    assert_one_line_error(run_cli("attest", str(ledger), "--key", str(private), "--out", str(tmp_path / "b.json"),
                                  cwd=str(tmp_path)), 2, "changed since")
    # No key yet; a key others may read; an existing output.
    assert_one_line_error(run_cli("attest", str(ledger), "--key", str(tmp_path / "nokey")), 2, "keygen")
    os.chmod(private, 0o644)
    assert_one_line_error(run_cli("attest", str(ledger), "--key", str(private)), 2, "chmod 600")


def test_keygen_never_replaces_a_key_unasked(tmp_path, keys):
    private, public = keys
    before = private.read_bytes()
    assert_one_line_error(run_cli("keygen", "--out", str(private)), 2, "--force")
    assert private.read_bytes() == before
    assert run_cli("keygen", "--out", str(private), "--force").returncode == 0
    assert private.read_bytes() != before


def test_a_migrated_campaign_is_attested_only_after_a_full_clean_audit(tmp_path, keys, approved):
    from tests.evidence.test_tamper import downgrade_to_schema_1

    private, _ = keys
    ledger, _ = approved
    downgrade_to_schema_1(ledger)
    proc = run_cli("attest", str(ledger), "--key", str(private), "--out", str(tmp_path / "a.json"), cwd=str(tmp_path))
    assert_one_line_error(proc, 2, "a verified campaign", "audit --all")
    assert run_cli("audit", str(ledger), "--all", "--workers", "1", cwd=str(tmp_path)).returncode == 0
    code, _, _ = _attest(tmp_path, ledger, private)
    assert code == 0
