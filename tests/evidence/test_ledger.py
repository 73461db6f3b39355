import re
import sqlite3

import pytest

from clearance.errors import LedgerError
from clearance.evidence import Ledger, export_campaign
from clearance.evidence.matching import find_resumable
from clearance.evidence.records import RolloutResult


def result(i, safe=True):
    return RolloutResult(index=i, seed=1000 + i, conditions={"g": -10.0}, record={"x": 0.1}, flags={"p": safe},
                         safe=safe, reward=1.5, length=100, end_reason="rest", wall_seconds=0.01)


SPEC = {"name": "s", "constraints": [{"name": "p", "quantity": "x", "abs_max": 0.2}]}
CONDITIONS = {"name": "c", "parameters": {"g": -10.0}}
RULE = {"rule": "bayes", "p0": 0.95}
IDENTITY = dict(domain="d", controller={"name": "c", "sha256": "ab" * 32}, spec=SPEC, conditions=CONDITIONS,
                rule=RULE, mode="sequential", master_seed=3, on_error="fail", versions={"v": 1})


def identity_columns(**over):
    ident = {"domain": "d", "controller_sha256": "ab" * 32, "spec_json": SPEC, "conditions_json": CONDITIONS,
             "rule_json": RULE, "mode": "sequential", "master_seed": 3}
    ident.update(over)
    return ident


def test_roundtrip_and_order(tmp_path):
    path = tmp_path / "l.sqlite"
    with Ledger(path) as led:
        cid = led.create_campaign(**IDENTITY)
        for i in (2, 0, 1):
            led.add_rollout(cid, result(i, safe=i != 1))
    with Ledger(path, create=False) as led:
        rows = list(led.rollouts(cid))
        assert [r.index for r in rows] == [0, 1, 2]
        assert [r.safe for r in rows] == [True, False, True]
        assert rows[0].conditions == {"g": -10.0} and rows[0].flags == {"p": True}
        assert led.campaign().controller_name == "c"


def test_duplicate_rollout_is_refused(tmp_path):
    with Ledger(tmp_path / "l.sqlite") as led:
        cid = led.create_campaign(**IDENTITY)
        led.add_rollout(cid, result(0))
        with pytest.raises(sqlite3.IntegrityError):
            led.add_rollout(cid, result(0))
        assert led.count(cid) == 1


@pytest.mark.parametrize(("override", "label"), [
    ({"controller_sha256": "cd" * 32}, "controller hash"),
    ({"spec_json": {"s": 2}}, "safety spec"),
    ({"conditions_json": {"c": 2}}, "condition distribution"),
    ({"rule_json": {"r": 2}}, "decision rule"),
    ({"master_seed": 4}, "master seed"),
])
def test_resume_refuses_any_mismatch(tmp_path, override, label):
    with Ledger(tmp_path / "l.sqlite") as led:
        led.create_campaign(**IDENTITY)
        assert find_resumable(led, identity_columns()).id == 1
        with pytest.raises(LedgerError, match=re.escape(f"expected the same {label} as campaign 1")):
            find_resumable(led, identity_columns(**override))


def test_not_a_ledger(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(LedgerError, match="not SQLite"):
        Ledger(text)
    other = tmp_path / "other.sqlite"
    sqlite3.connect(other).execute("CREATE TABLE t (x)").connection.commit()
    with pytest.raises(LedgerError, match="an SQLite file of another kind"):
        Ledger(other)
    empty = tmp_path / "empty.sqlite"
    empty.write_bytes(b"")
    with Ledger(empty) as led:  # an empty (touched) file becomes a new ledger
        assert led.campaigns() == []
    with pytest.raises(LedgerError, match="existing directory"):
        Ledger(tmp_path / "missing" / "l.sqlite")


def test_truncated_ledger_is_detected(tmp_path):
    path = tmp_path / "l.sqlite"
    with Ledger(path) as led:
        cid = led.create_campaign(**IDENTITY)
        led.add_rollouts(cid, [result(i) for i in range(2000)])
        led.conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(LedgerError):
        with Ledger(path, create=False) as led:
            list(led.rollouts(cid))


def test_unknown_campaign(tmp_path):
    with Ledger(tmp_path / "l.sqlite") as led:
        led.create_campaign(**IDENTITY)
        with pytest.raises(LedgerError, match=re.escape("expected a campaign id among [1], got 7")):
            led.campaign(7)


def test_export_csv_and_json(tmp_path):
    with Ledger(tmp_path / "l.sqlite") as led:
        cid = led.create_campaign(**IDENTITY)
        led.add_rollouts(cid, [result(i) for i in range(5)])
        out = export_campaign(led, cid, tmp_path / "e.csv")
        lines = out.read_text().splitlines()
        assert lines[0].startswith("idx,seed,safe") and len(lines) == 6
        assert "zeta.g" in lines[0] and "pass.p" in lines[0]
        js = export_campaign(led, cid, tmp_path / "e.json")
        assert '"rollouts"' in js.read_text()
        with pytest.raises(Exception, match="does not exist yet"):
            export_campaign(led, cid, tmp_path / "e.csv")


def test_a_ledger_read_as_malformed_for_a_moment_is_read_again(tmp_path, monkeypatch):
    """A DatabaseError other than "not a database" (an image read while another process finished
    with it) is tried once more, then said as what it is — never "a file of another kind"."""
    from clearance.evidence import schema

    path = tmp_path / "l.sqlite"
    with Ledger(path) as led:
        led.create_campaign(**IDENTITY)
    real, failures = schema._format_row, []

    def flaky(conn):
        if len(failures) < failing:
            failures.append(1)
            raise sqlite3.DatabaseError("database disk image is malformed")
        return real(conn)

    monkeypatch.setattr(schema, "_format_row", flaky)
    failing = 1
    with Ledger(path, create=False, readonly=True) as led:
        assert [c.id for c in led.campaigns()] == [1]
    failures.clear()
    failing = 2
    with pytest.raises(LedgerError, match="expected a readable ledger.*malformed"):
        Ledger(path, create=False, readonly=True)
