"""The keyed chain: a per-user key (HMAC) that a forger who knows the unkeyed chain does not have."""

from __future__ import annotations

import os
import sqlite3
import stat

import pytest

from clearance.cli import main
from clearance.errors import LedgerError
from clearance.evidence import Ledger
from clearance.evidence.keys import KEY_ENV, load_key
from tests.cli.helpers import assert_one_line_error, run_cli, run_json

ARGS = ["validate", "--controller", "tuned-heuristic", "--conditions", "nominal", "--max-rollouts", "60",
        "--min-rollouts", "10", "--workers", "1", "--quiet"]


@pytest.fixture
def own_key(tmp_path, monkeypatch):
    path = tmp_path / "keys" / "key"
    monkeypatch.setenv(KEY_ENV, str(path))
    return path


def test_the_key_is_made_on_first_use_readable_only_by_its_owner(own_key):
    key = load_key()
    assert own_key.is_file() and stat.S_IMODE(own_key.stat().st_mode) == 0o600
    assert load_key() == key and len(key.id) == 16 and key.id not in own_key.read_text()
    os.chmod(own_key, 0o644)
    with pytest.raises(LedgerError, match="readable only by its owner"):
        load_key()
    os.chmod(own_key, 0o600)
    own_key.write_text("not a key\n")
    with pytest.raises(LedgerError, match="32 hex bytes"):
        load_key()


def test_every_row_and_the_seal_are_tagged_and_checked(own_key, tmp_path):
    ledger = tmp_path / "l.sqlite"
    code, out = run_json(*ARGS, "--ledger", str(ledger))
    assert code == 0
    with sqlite3.connect(ledger) as conn:
        key_id, tag = conn.execute("SELECT key_id, tag FROM campaigns").fetchone()
        untagged = conn.execute("SELECT COUNT(*) FROM rollouts WHERE tag IS NULL").fetchone()[0]
    assert key_id == load_key().id and tag and untagged == 0
    assert run_json("ledger", str(ledger))[1]["campaigns"][0]["keyed"] == "verified"
    with sqlite3.connect(ledger) as conn:  # one tag changed: refused on every read
        # Its first byte made another (a fresh key each run: 1 tag in 256 already starts with 00).
        before = conn.execute("SELECT tag FROM rollouts WHERE idx = 3").fetchone()[0]
        conn.execute("UPDATE rollouts SET tag = (CASE WHEN substr(tag, 1, 2) = '00' THEN 'ff' ELSE '00' END)"
                     " || substr(tag, 3) WHERE idx = 3")
        assert conn.execute("SELECT tag FROM rollouts WHERE idx = 3").fetchone()[0] != before
    assert_one_line_error(run_cli("ledger", str(ledger)), 2, "row 3", "key's tag")


def test_another_users_campaign_is_shown_but_never_built_on(own_key, tmp_path, monkeypatch, capsys):
    ledger = tmp_path / "l.sqlite"
    assert run_cli(*ARGS, "--ledger", str(ledger)).returncode == 0
    monkeypatch.setenv(KEY_ENV, str(tmp_path / "other" / "key"))  # another user, another key
    listing = run_json("ledger", str(ledger))[1]["campaigns"][0]
    assert listing["keyed"] == "another key" and listing["decision"] == "approve"
    assert_one_line_error(run_cli(*ARGS, "--ledger", str(ledger), "--resume"), 2, "keyed with this user's key",
                          KEY_ENV)
    monkeypatch.setenv(KEY_ENV, str(own_key))
    assert main([*ARGS, "--ledger", str(ledger), "--resume"]) == 0


def test_a_pre_key_campaign_is_unkeyed_until_a_full_audit_vouches_for_it(own_key, tmp_path):
    ledger = tmp_path / "l.sqlite"
    assert run_cli(*ARGS, "--ledger", str(ledger)).returncode == 0
    with sqlite3.connect(ledger) as conn:  # as schema 4 held it: no key columns
        for table, col in (("campaigns", "key_id"), ("campaigns", "tag"), ("rollouts", "tag"), ("audits", "tag")):
            conn.execute(f"ALTER TABLE {table} DROP COLUMN {col}")
        conn.execute("UPDATE meta SET value = '4' WHERE key = 'schema_version'")
    assert run_json("ledger", str(ledger))[1]["campaigns"][0]["keyed"] == "unkeyed"
    assert_one_line_error(run_cli(*ARGS, "--ledger", str(ledger), "--resume"), 2, "is unkeyed")
    code, out = run_json("audit", str(ledger), "--all")
    assert code == 0 and out["clean"]
    assert run_json("ledger", str(ledger))[1]["campaigns"][0]["keyed"] == "verified"
    assert run_cli(*ARGS, "--ledger", str(ledger), "--resume").returncode == 0
    with Ledger(ledger, create=False, readonly=True) as led:
        assert led.campaign().keyed == "verified"
