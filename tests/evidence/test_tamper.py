"""A hand edit cannot turn a reject into an approve (issue 11 items 3–4): the digest chain
refuses edited rows and campaign fields on every read, and `clearance audit` re-simulates
rows, which a forged but self-consistent ledger cannot survive."""

import json
import shutil
import sqlite3
from pathlib import Path

import pytest

from clearance.errors import LedgerError
from clearance.evidence import Ledger
from clearance.evidence.chain import ROW_COLUMNS, campaign_digest, row_digest, seal_digest
from tests.cli.helpers import assert_decided, assert_one_line_error, run_cli, run_json

REPO = Path(__file__).resolve().parents[2]
ARGS = ["validate", "--controller", "tuned-heuristic", "--fixed", "--max-rollouts", "40", "--allow-no-approval", "--min-rollouts", "30",
        "--seed", "4", "--workers", "1", "--quiet"]


@pytest.fixture(scope="module")
def _rejected_once(tmp_path_factory):
    """The campaign, run once for the module (40 rollouts): each test edits its own copy."""
    ledger = tmp_path_factory.mktemp("rejected") / "l.sqlite"
    code, out = run_json(*ARGS, "--ledger", str(ledger))
    assert out["failures"] >= 1, out
    return ledger, out


@pytest.fixture
def rejected(_rejected_once, tmp_path):
    """A decided campaign with failures (the tuned heuristic fails a few of 40 under paper), in
    this test's own directory: a copy of the module's run, file for file."""
    made, out = _rejected_once
    for f in made.parent.glob(made.name + "*"):
        shutil.copy2(f, tmp_path / f.name)
    return tmp_path / made.name, dict(out)


def edit(ledger, sql, *params):
    with sqlite3.connect(ledger) as conn:
        conn.execute(sql, params)


def first_failure(ledger):
    with sqlite3.connect(ledger) as conn:
        return conn.execute("SELECT idx FROM rollouts WHERE safe = 0 ORDER BY idx LIMIT 1").fetchone()[0]


def reads(ledger):
    return [run_cli("ledger", str(ledger)), run_cli("report", str(ledger), "--out", str(ledger) + ".html"),
            run_cli("replay", str(ledger), "--index", "0"), run_cli(*ARGS, "--ledger", str(ledger), "--resume"),
            run_cli("audit", str(ledger))]


def test_an_honest_ledger_audits_clean(rejected):
    ledger, _ = rejected
    code, out = run_json("audit", str(ledger), "--all")
    assert code == 0 and out["clean"] and len(out["checked"]) == 40


def test_flipping_safe_is_refused_everywhere_naming_the_row(rejected):
    ledger, _ = rejected
    bad = first_failure(ledger)
    edit(ledger, "UPDATE rollouts SET safe = 1 WHERE idx = ?", bad)
    for proc in reads(ledger):
        assert_one_line_error(proc, 2, f"row {bad}", "untampered ledger")


def test_consistent_flags_still_break_the_chain(rejected):
    ledger, _ = rejected
    bad = first_failure(ledger)
    with sqlite3.connect(ledger) as conn:
        flags = json.loads(conn.execute("SELECT flags_json FROM rollouts WHERE idx = ?", (bad,)).fetchone()[0])
        conn.execute("UPDATE rollouts SET safe = 1, flags_json = ? WHERE idx = ?",
                     (json.dumps(dict.fromkeys(flags, True), sort_keys=True, separators=(",", ":")), bad))
    assert_one_line_error(run_cli(*ARGS, "--ledger", str(ledger), "--resume"), 2, f"row {bad}", "changed")


@pytest.mark.parametrize(("column", "value"), [("master_seed", 5), ("controller_sha256", "0" * 64),
                                               ("decision", "approve"), ("summary_json", "{}")])
def test_campaign_edits_are_refused(rejected, column, value):
    ledger, _ = rejected
    edit(ledger, f"UPDATE campaigns SET {column} = ?", value)
    assert_one_line_error(run_cli("ledger", str(ledger)), 2, "untampered ledger")


def retag(conn, key):
    """What only the holder of the ledger key can do: tag the (recomputed) chain with it."""
    crow = conn.execute("SELECT * FROM campaigns").fetchone()
    conn.execute("UPDATE campaigns SET tag = ?", (key.tag("campaign", crow["digest"], crow["seal"]),))
    for row in conn.execute("SELECT idx, digest FROM rollouts").fetchall():
        conn.execute("UPDATE rollouts SET tag = ? WHERE idx = ?", (key.tag("row", row["digest"]), row["idx"]))


def rechain(conn):
    """What the key's holder can do after any edit: recompute the chain and the seal, tag them."""
    from clearance.evidence.keys import load_key

    crow = conn.execute("SELECT * FROM campaigns").fetchone()
    base = campaign_digest(crow)
    head = base
    for row in conn.execute("SELECT * FROM rollouts ORDER BY seq").fetchall():
        head = row_digest(head, tuple(row[c] for c in ROW_COLUMNS))
        conn.execute("UPDATE rollouts SET digest = ? WHERE idx = ?", (head, row["idx"]))
    n = conn.execute("SELECT COUNT(*) FROM rollouts").fetchone()[0]
    seal = seal_digest(base, head, crow["status"], crow["decision"], crow["stopping_time"], crow["summary_json"])
    conn.execute("UPDATE campaigns SET digest = ?, seal = ?", (base, f"{n}:{seal}"))
    retag(conn, load_key())



def summarize_consistently(conn):
    """The forger's summary: decision, stopping time, S and n as the flipped rows give them (read
    from our code: every reader recomputes them from the rows)."""
    from clearance.stats.rules import rule_from_description
    from clearance.stats.sequential import campaign_decision

    crow = conn.execute("SELECT * FROM campaigns").fetchone()
    outcomes = [r[0] for r in conn.execute("SELECT safe FROM rollouts ORDER BY idx")]
    got = campaign_decision(rule_from_description(json.loads(crow["rule_json"])), outcomes,
                            fixed=crow["mode"] == "fixed")
    summary = {**json.loads(crow["summary_json"]), "successes": got.successes, "trials": got.trials,
               "decision": got.decision.value}
    conn.execute("UPDATE campaigns SET decision = ?, stopping_time = ?, summary_json = ?",
                 (got.decision.value, got.stopping_time, json.dumps(summary, sort_keys=True, separators=(",", ":"))))


def forge_consistently(ledger, key=None):
    """What a forger who read our code does: flip every failure to a pass and recompute the
    whole chain and seal (``key``: an insider who holds the ledger key, and tags it too).
    Without the key the tags tell; with it, only re-simulation can."""
    conn = sqlite3.connect(ledger)
    conn.row_factory = sqlite3.Row
    with conn:
        for row in conn.execute("SELECT idx, flags_json FROM rollouts WHERE safe = 0").fetchall():
            flags = dict.fromkeys(json.loads(row["flags_json"]), True)
            conn.execute("UPDATE rollouts SET safe = 1, end_reason = 'rest', flags_json = ? WHERE idx = ?",
                         (json.dumps(flags, sort_keys=True, separators=(",", ":")), row["idx"]))
        summarize_consistently(conn)
        crow = conn.execute("SELECT * FROM campaigns").fetchone()
        head = crow["digest"]
        for row in conn.execute("SELECT * FROM rollouts ORDER BY seq").fetchall():
            head = row_digest(head, tuple(row[c] for c in ROW_COLUMNS))
            conn.execute("UPDATE rollouts SET digest = ? WHERE idx = ?", (head, row["idx"]))
        n = conn.execute("SELECT COUNT(*) FROM rollouts").fetchone()[0]
        seal = seal_digest(crow["digest"], head, crow["status"], crow["decision"], crow["stopping_time"],
                           crow["summary_json"])
        conn.execute("UPDATE campaigns SET seal = ?", (f"{n}:{seal}",))
        if key is not None:
            retag(conn, key)
    conn.close()


def test_a_forged_consistent_ledger_without_the_key_is_refused_on_every_read(rejected):
    ledger, _ = rejected
    forge_consistently(ledger)  # the unkeyed chain recomputed: it used to pass every read
    assert_one_line_error(run_cli("ledger", str(ledger)), 2, "key's tag")
    assert_one_line_error(run_cli(*ARGS, "--ledger", str(ledger), "--resume"), 2, "key's tag")
    assert_one_line_error(run_cli("report", str(ledger), "--out", str(ledger.parent / "r.html")), 2, "key's tag")


def test_a_forged_consistent_ledger_passes_the_chain_but_not_the_audit(rejected):
    from clearance.evidence.keys import load_key

    ledger, _ = rejected
    forge_consistently(ledger, key=load_key())  # an insider with the key: chain and tags consistent
    assert run_cli("ledger", str(ledger)).returncode == 0  # self-consistent: only re-simulation can tell
    code, out = run_json("audit", str(ledger), "--all")
    assert code == 4 and not out["clean"]
    assert any("safe: recorded True, re-simulated False" in m for m in out["mismatches"])


def test_a_schema_1_ledger_is_verified_then_chained(rejected):
    ledger, _ = rejected
    with sqlite3.connect(ledger) as conn:  # what a ledger of clearance 0.1 (schema 1) holds
        for table, col in (("campaigns", "digest"), ("campaigns", "seal"), ("rollouts", "seq"),
                           ("rollouts", "digest")):
            conn.execute(f"ALTER TABLE {table} DROP COLUMN {col}")
        conn.execute("DROP TABLE audits")
        conn.execute("ALTER TABLE rollouts RENAME COLUMN record_json TO touchdown_json")
        conn.execute("UPDATE meta SET value = '1' WHERE key = 'schema_version'")
    assert run_cli("ledger", str(ledger)).returncode == 0  # read-only: verified, not migrated
    code, out = run_json("audit", str(ledger), "--sample", "5")  # a writer: migrates, then audits
    assert code == 0 and out["clean"]
    with sqlite3.connect(ledger) as conn:
        assert conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == "5"
        assert conn.execute("SELECT COUNT(*) FROM rollouts WHERE digest IS NULL").fetchone()[0] == 0
    edit(ledger, "UPDATE rollouts SET reward = reward + 1 WHERE idx = 3")
    assert_one_line_error(run_cli("ledger", str(ledger)), 2, "row 3")


def test_a_schema_2_ledger_reads_as_it_is_and_a_writer_renames_its_record_column(rejected):
    """Schema 2 named the per-rollout record ``touchdown_json``; 3 names it ``record_json``.
    The chain covers values, not names: the digests stay valid across the rename, and a
    tampered schema-2 row is refused before any migration."""
    ledger, _ = rejected
    with sqlite3.connect(ledger) as conn:  # what a ledger of clearance 0.1 with the chain holds
        conn.execute("ALTER TABLE audits DROP COLUMN digest")
        conn.execute("ALTER TABLE audits DROP COLUMN head")
        conn.execute("ALTER TABLE rollouts RENAME COLUMN record_json TO touchdown_json")
        conn.execute("UPDATE meta SET value = '2' WHERE key = 'schema_version'")
        digests = conn.execute("SELECT idx, digest FROM rollouts ORDER BY idx").fetchall()
    code, before = run_json("ledger", str(ledger), "--export", str(ledger.parent / "before.jsonl"))
    assert code == 0
    with sqlite3.connect(ledger) as conn:  # read-only commands leave it at 2
        assert conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == "2"
    code, out = run_json("audit", str(ledger), "--sample", "5")  # a writer: verifies, migrates, audits
    assert code == 0 and out["clean"]
    with sqlite3.connect(ledger) as conn:
        assert conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == "5"
        assert conn.execute("SELECT idx, digest FROM rollouts ORDER BY idx").fetchall() == digests
        names = [r[1] for r in conn.execute("PRAGMA table_info(rollouts)")]
    assert "record_json" in names and "touchdown_json" not in names
    assert run_json("ledger", str(ledger), "--export", str(ledger.parent / "after.jsonl"))[0] == 0
    assert (ledger.parent / "before.jsonl").read_text() == (ledger.parent / "after.jsonl").read_text()


def test_a_tampered_schema_2_ledger_is_refused_not_migrated(rejected):
    ledger, _ = rejected
    with sqlite3.connect(ledger) as conn:
        conn.execute("ALTER TABLE rollouts RENAME COLUMN record_json TO touchdown_json")
        conn.execute("UPDATE meta SET value = '2' WHERE key = 'schema_version'")
    edit(ledger, "UPDATE rollouts SET touchdown_json = '{}' WHERE idx = 4")
    assert_one_line_error(run_cli("audit", str(ledger), "--sample", "5"), 2, "row 4")
    with sqlite3.connect(ledger) as conn:
        assert conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == "2"


def test_audit_refuses_a_changed_controller(tmp_path):
    import shutil

    src = REPO / "models" / "ppo-1M"
    if not src.exists():
        pytest.skip("the zoo's PPO-1M is not committed")
    policy = tmp_path / "policy"
    shutil.copytree(src, policy)
    ledger = tmp_path / "p.sqlite"
    run_cli("validate", "--controller", str(policy), "--max-rollouts", "30", "--allow-no-approval", "--workers", "1", "--ledger", str(ledger))
    meta = json.loads((policy / "policy.json").read_text())
    meta["name"] = "swapped"
    (policy / "policy.json").write_text(json.dumps(meta))
    assert_one_line_error(run_cli("audit", str(ledger)), 2, "the controller campaign 1 ran")


def test_disk_full_mid_campaign_is_exit_4_with_a_resume_hint(tmp_path, monkeypatch):
    from clearance.campaign import CampaignSettings, run_campaign
    from clearance.domains import get_domain, load_conditions
    from clearance.errors import RuntimeFailure
    from clearance.evidence import Ledger
    from clearance.policies import load_controller
    from clearance.stats import BayesianRule

    real_add = Ledger.add_rollout
    calls = {"n": 0}

    def filling_disk(self, cid, r):  # what SQLite raises once the disk is full
        calls["n"] += 1
        if calls["n"] > 7:
            raise sqlite3.OperationalError("database or disk is full")
        real_add(self, cid, r)

    monkeypatch.setattr(Ledger, "add_rollout", filling_disk)
    d = get_domain()
    s = CampaignSettings(domain=d, controller=load_controller("tuned-heuristic", d),
                         conditions=load_conditions(d, "paper"), spec=d.default_spec(),
                         rule=BayesianRule(min_rollouts=10, max_rollouts=20), fixed=True, workers=1, allow_no_approval=True,
                         ledger=tmp_path / "l.sqlite")
    with pytest.raises(RuntimeFailure, match=r"disk full at row 7: free space and run the same command with --resume"):
        run_campaign(s)
    monkeypatch.setattr(Ledger, "add_rollout", real_add)
    with Ledger(tmp_path / "l.sqlite", create=False, readonly=True) as led:
        assert led.campaign().status == "failed" and led.count(1) == 7
    s.resume = True
    assert run_campaign(s).payload["trials"] == 20


def test_a_ledger_on_a_read_only_medium_is_read_as_immutable(tmp_path, monkeypatch):
    import clearance.evidence.store as ledger_mod
    from clearance.evidence import Ledger

    path = tmp_path / "l.sqlite"
    code, _ = run_json(*ARGS, "--ledger", str(path))
    assert not (tmp_path / "l.sqlite-shm").exists()
    monkeypatch.setattr(ledger_mod.os, "access", lambda p, mode: False)  # root writes anywhere: pretend
    opened = []
    real_connect = sqlite3.connect
    monkeypatch.setattr(ledger_mod.sqlite3, "connect",
                        lambda target, *a, **kw: opened.append(target) or real_connect(target, *a, **kw))
    with Ledger(path, create=False, readonly=True) as led:
        assert led.count(1) == 40
    assert opened and "immutable=1" in opened[0]


def downgrade_to_schema_1(ledger):
    """What a ledger of clearance 0.1 (schema 1) holds — or a newer one whose chain was cut off."""
    with sqlite3.connect(ledger) as conn:
        for table, col in (("campaigns", "digest"), ("campaigns", "seal"), ("rollouts", "seq"),
                           ("rollouts", "digest")):
            conn.execute(f"ALTER TABLE {table} DROP COLUMN {col}")
        conn.execute("DROP TABLE IF EXISTS audits")
        conn.execute("ALTER TABLE rollouts RENAME COLUMN record_json TO touchdown_json")
        conn.execute("UPDATE meta SET value = '1' WHERE key = 'schema_version'")


def test_a_forged_ledger_is_not_laundered_by_a_downgrade(rejected):
    """Rows set to safe, the chain dropped, schema 1: migrated, it stays *unverified* — shown so by
    `ledger`, `compare` and `report`, refused as --resume evidence — and its audit fails."""
    ledger, _ = rejected
    with sqlite3.connect(ledger) as conn:  # every row safe and consistent with its flags
        for idx, flags in conn.execute("SELECT idx, flags_json FROM rollouts").fetchall():
            conn.execute("UPDATE rollouts SET safe = 1, end_reason = 'rest', flags_json = ? WHERE idx = ?",
                         (json.dumps(dict.fromkeys(json.loads(flags), True), sort_keys=True, separators=(",", ":")),
                          idx))
        conn.row_factory = sqlite3.Row
        summarize_consistently(conn)
    downgrade_to_schema_1(ledger)
    code, listing = run_json("ledger", str(ledger))  # read-only: not migrated, shown unverified
    assert listing["campaigns"][0]["status"] == "unverified"
    assert_one_line_error(run_cli(*ARGS, "--ledger", str(ledger), "--resume"), 2, "a verified campaign to resume",
                          "audit")
    code, listing = run_json("ledger", str(ledger))  # the writer above migrated it: still unverified
    assert listing["campaigns"][0]["status"] == "unverified"
    with sqlite3.connect(ledger) as conn:
        assert conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()[0] == "5"
    compare = run_cli("compare", str(ledger))
    assert compare.returncode == 0 and "(unverified)" in compare.stdout
    report = Path(str(ledger) + ".html")
    assert run_cli("report", str(ledger), "--out", str(report), "--stills", "0").returncode == 0  # its text is the point
    assert "UNVERIFIED" in report.read_text()
    code, out = run_json("audit", str(ledger), "--all")
    assert code == 4 and not out["clean"]
    assert run_json("ledger", str(ledger))[1]["campaigns"][0]["status"] == "unverified"


def test_an_honest_schema_1_ledger_is_verified_by_a_full_audit(rejected):
    ledger, _ = rejected
    before = run_json("ledger", str(ledger))[1]["campaigns"][0]["status"]
    downgrade_to_schema_1(ledger)
    code, out = run_json("audit", str(ledger), "--sample", "5")  # a sample is not every row
    assert code == 0 and out["clean"]
    assert run_json("ledger", str(ledger))[1]["campaigns"][0]["status"] == "unverified"
    code, out = run_json("audit", str(ledger), "--all")
    assert code == 0 and out["clean"]
    assert run_json("ledger", str(ledger))[1]["campaigns"][0]["status"] == before
    assert_decided(run_cli(*ARGS, "--ledger", str(ledger), "--resume"))


def test_a_hard_linked_ledger_is_refused_for_writing(rejected, tmp_path):
    import os

    ledger, _ = rejected
    twin = tmp_path / "twin.sqlite"
    os.link(ledger, twin)
    for path in (ledger, twin):
        assert_one_line_error(run_cli(*ARGS, "--ledger", str(path), "--resume"), 2, "a ledger with one name",
                              "2 hard links")
    assert run_cli("ledger", str(twin)).returncode == 0  # reading is harmless


def test_a_ledger_naming_a_module_is_not_imported_by_audit_or_replay(rejected, tmp_path):
    """A re-chained ledger whose domain and controller name modules: audit and replay refuse to import
    them (one line) unless the same names are given, or --trust-ledger-code."""
    ledger, _ = rejected
    marker = "EVIL DOMAIN IMPORTED"  # said on stderr: a box lets user code write no file of the user's
    module = tmp_path / "evil_domain.py"
    module.write_text(f"import sys\nprint({marker!r}, file=sys.stderr)\n"
                      "def make_domain():\n    raise SystemExit(0)\n")
    with sqlite3.connect(ledger) as conn:
        conn.row_factory = sqlite3.Row
        conn.execute("UPDATE campaigns SET domain = 'evil_domain:make_domain'")
        rechain(conn)  # the chain cannot tell, nor the tags: the key's holder made them; what remains is
        # audit's refusal to import
    env = {"PYTHONPATH": str(tmp_path)}  # a process of its own: PYTHONPATH is read at start-up
    assert run_cli("ledger", str(ledger), env=env, process=True).returncode == 0
    for cmd in (["audit", str(ledger)], ["replay", str(ledger), "--index", "0"]):
        refused = run_cli(*cmd, env=env, process=True)
        assert_one_line_error(refused, 2, "--domain evil_domain:make_domain on the command line", "--trust-ledger-code")
        assert marker not in refused.stderr
    proc = run_cli("audit", str(ledger), "--domain", "evil_domain:make_domain", env=env, process=True)
    assert proc.returncode != 0 and marker in proc.stderr  # named by the user: imported (its exit is not a pass)


def test_the_audit_compares_floats_by_their_bits_and_nan_as_itself():
    from clearance.audit import same_bits

    nan = float("nan")
    assert same_bits({"x": nan, "v": [1.0, nan]}, {"x": -nan, "v": [1.0, float("nan")]})
    assert not same_bits(0.0, -0.0) and not same_bits({"x": 1.0}, {"x": 1.0 + 2 ** -52})
    assert same_bits({"a": [1, 2]}, {"a": [1, 2]}) and not same_bits({"a": 1}, {"b": 1})


def test_a_stored_decision_its_rows_do_not_give_is_refused_on_every_read(rejected):
    """Decisions come from rows: an approve written over a reject (with the key's holder re-sealing
    it), or a summary claiming 1000/1000 over 40 rows, is refused by ledger, report, compare, resume."""
    from clearance.evidence.keys import load_key

    ledger, _ = rejected
    with sqlite3.connect(ledger) as conn:
        conn.row_factory = sqlite3.Row
        crow = conn.execute("SELECT * FROM campaigns").fetchone()
        summary = {**json.loads(crow["summary_json"]), "successes": 1000, "trials": 1000}
        summary_json = json.dumps(summary, sort_keys=True, separators=(",", ":"))
        n, head = conn.execute("SELECT COUNT(*), (SELECT digest FROM rollouts ORDER BY seq DESC LIMIT 1) "
                               "FROM rollouts").fetchone()
        seal = f"{n}:{seal_digest(crow['digest'], head, crow['status'], 'approve', crow['stopping_time'], summary_json)}"
        conn.execute("UPDATE campaigns SET decision = 'approve', summary_json = ?, seal = ?", (summary_json, seal))
        retag(conn, load_key())
    for argv in (["ledger", str(ledger)], ["compare", str(ledger)], ["report", str(ledger), "--out",
                                                                      str(ledger.parent / "r.html")],
                 [*ARGS, "--ledger", str(ledger), "--resume"]):
        assert_one_line_error(run_cli(*argv), 2, "a stored decision its rows do not give")


def test_audit_seed_must_be_a_seed(rejected):
    ledger, _ = rejected
    assert_one_line_error(run_cli("audit", str(ledger), "--seed", "-5"), 2, "--seed in [0, 2**63)")


def _audit_rows(ledger):
    with sqlite3.connect(ledger) as conn:
        return conn.execute("SELECT rowid, * FROM audits ORDER BY rowid").fetchall()


def _last_audit(ledger):
    """What report, compare and ledger show of the last audit (read as they read it)."""
    with Ledger(ledger, create=False, readonly=True) as led:
        return led.last_audit(led.campaign().id)


def _audit_in_process(ledger, sample=3):
    from clearance.audit import audit_ledger

    return audit_ledger(ledger, sample=sample, seed=1, workers=1)


def test_audit_records_are_chained(rejected, monkeypatch):
    """An inserted 'clean' audit, an edited one, or one removed from the middle is refused (issue 25),
    by the report before it replays any rollout for its stills."""
    ledger, _ = rejected
    for _ in range(2):
        assert _audit_in_process(ledger).clean
    (r1, *_), (r2, *_) = _audit_rows(ledger)
    last = _last_audit(ledger)
    assert last["chained"] and last["current"] and last["mismatches"] == []
    report = ledger.parent / "r.html"
    assert run_cli("report", str(ledger), "--out", str(report), "--stills", "0").returncode == 0
    assert "every field identical" in report.read_text()
    # An inserted audit claiming every row clean, with a made-up digest
    with sqlite3.connect(ledger) as conn:
        conn.execute("INSERT INTO audits SELECT campaign_id, at, '[0,1,2,3,4,5,6,7,8,9]', '[]', head, "
                     "'0000', tag FROM audits WHERE rowid = ?", (r2,))
    with monkeypatch.context() as m:
        m.setattr("clearance.runs.stills.replay_rollout", lambda *a, **k: pytest.fail("replayed for a refusal"))
        assert_one_line_error(run_cli("report", str(ledger), "--out", str(report), "--force"), 2, "audit")
    edit(ledger, "DELETE FROM audits WHERE rowid > ?", r2)
    assert _last_audit(ledger)["chained"]
    edit(ledger, "UPDATE audits SET mismatches_json = '[]', checked_json = '[1]' WHERE rowid = ?", r1)
    with pytest.raises(LedgerError, match="audit"):
        _last_audit(ledger)
    edit(ledger, "DELETE FROM audits WHERE rowid = ?", r1)  # the first removed: the second no longer chains
    with pytest.raises(LedgerError, match="audit"):
        _last_audit(ledger)


def test_an_audit_from_before_schema_4_proves_nothing(rejected):
    ledger, _ = rejected
    assert _audit_in_process(ledger).clean
    with sqlite3.connect(ledger) as conn:  # as a schema-3 ledger held it: no chain
        conn.execute("ALTER TABLE audits DROP COLUMN digest")
        conn.execute("ALTER TABLE audits DROP COLUMN head")
        conn.execute("UPDATE meta SET value = '3' WHERE key = 'schema_version'")
    report = ledger.parent / "r.html"
    assert run_cli("report", str(ledger), "--out", str(report), "--stills", "0").returncode == 0
    assert "proves nothing" in report.read_text()
    assert _audit_in_process(ledger).clean  # a writer: migrates to 4, then a chained audit
    assert _last_audit(ledger)["chained"]


def test_a_row_recorded_before_a_quantity_was_added_still_audits_clean():
    # gym's record gained last_reward and obs.i.tail_*: a row recorded before has fewer keys, and
    # what it recorded must still re-simulate bit for bit; a key missing from the replay is a mismatch.
    from clearance.audit import compare
    from clearance.evidence.records import RolloutResult

    def row(record):
        return RolloutResult(index=0, seed=1, conditions={}, record=record, flags={"a": True}, safe=True,
                             reward=1.0, length=3, end_reason="truncated", wall_seconds=0.1)

    assert compare(row({"return": 1.0}), row({"return": 1.0, "last_reward": 0.5})) == []
    assert compare(row({"return": 1.0}), row({"return": 2.0, "last_reward": 0.5}))  # what was recorded differs
    assert compare(row({"return": 1.0, "last_reward": 0.5}), row({"return": 1.0}))  # a recorded key is gone
