"""Malformed but chained ledgers (issue 34, item 6): a campaign field of the wrong JSON type, a
missing key, a negative seed, a deep array, a missing table — re-chained and tagged with the
user's own key, so that only the readers' own checks stand between them and an internal error.
Every read answers in one line with exit 2 (or reads it fine), never exit 4 or a traceback."""

import shutil
import sqlite3

import pytest

from tests.cli.helpers import assert_decided, run_cli
from tests.evidence.test_tamper import rechain

ARGS = ["validate", "--domain", "calibration", "--controller", "candidate-1", "--max-rollouts", "60",
        "--min-rollouts", "30", "--workers", "1", "--quiet"]


@pytest.fixture(scope="module")
def honest(tmp_path_factory):
    ledger = tmp_path_factory.mktemp("honest") / "l.sqlite"
    r = run_cli(*ARGS, "--ledger", str(ledger))
    assert_decided(r)
    return ledger


DEEP = "[" * 100_000 + "]" * 100_000
CAMPAIGN_EDITS = {
    "controller is a list": ("controller_json", "[]"),
    "controller without sha256": ("controller_json", '{"kind":"builtin","name":"candidate-1","spec":"candidate-1"}'),
    "spec without constraints": ("spec_json", '{"name":"x"}'),
    "spec is a number": ("spec_json", "7"),
    "conditions without parameters": ("conditions_json", '{"name":"x"}'),
    "rule is a deep array": ("rule_json", DEEP),
    "rule is a string": ("rule_json", '"bayes"'),
    "versions is a list": ("versions_json", "[1]"),
    "summary is a list": ("summary_json", "[]"),
    "negative master seed": ("master_seed", -5),
    "master seed is text": ("master_seed", "seven"),
}
ROW_EDITS = {
    "a row's record is a list": "UPDATE rollouts SET record_json = '[1, 2]' WHERE idx = 0",
    "a row's flags are a string": "UPDATE rollouts SET flags_json = '\"safe\"' WHERE idx = 0",
    "a row's conditions are a deep array": f"UPDATE rollouts SET conditions_json = '{DEEP}' WHERE idx = 0",
}


def _reads(ledger, tmp_path):
    return {"ledger": run_cli("ledger", str(ledger)),
            "report": run_cli("report", str(ledger), "--out", str(tmp_path / "r.html")),
            "compare": run_cli("compare", str(ledger), "--json"),
            "audit": run_cli("audit", str(ledger), "--sample", "2"),
            "resume": run_cli(*ARGS, "--ledger", str(ledger), "--resume")}


def _assert_answered(reads):
    for name, proc in reads.items():
        assert proc.returncode != 4 and "Traceback" not in proc.stderr, (name, proc.returncode, proc.stderr[-800:])
        if proc.returncode == 2:
            assert len(proc.stderr.strip().splitlines()) == 1 and "expected" in proc.stderr, (name, proc.stderr)


def _copy(honest, tmp_path):
    ledger = tmp_path / "l.sqlite"
    shutil.copyfile(honest, ledger)
    conn = sqlite3.connect(ledger)
    conn.row_factory = sqlite3.Row
    return ledger, conn


@pytest.mark.parametrize("case", sorted(CAMPAIGN_EDITS))
def test_a_malformed_chained_campaign_is_one_line_everywhere(honest, tmp_path, case):
    column, value = CAMPAIGN_EDITS[case]
    ledger, conn = _copy(honest, tmp_path)
    with conn:
        conn.execute(f"UPDATE campaigns SET {column} = ?", (value,))
        rechain(conn)
    conn.close()
    _assert_answered(_reads(ledger, tmp_path))


@pytest.mark.parametrize("case", sorted(ROW_EDITS))
def test_a_malformed_chained_row_is_one_line_everywhere(honest, tmp_path, case):
    ledger, conn = _copy(honest, tmp_path)
    with conn:
        conn.execute(ROW_EDITS[case])
        rechain(conn)
    conn.close()
    _assert_answered(_reads(ledger, tmp_path))


def test_a_ledger_without_its_rollouts_table_is_one_line(honest, tmp_path):
    ledger, conn = _copy(honest, tmp_path)
    with conn:
        conn.execute("DROP TABLE rollouts")
    conn.close()
    _assert_answered(_reads(ledger, tmp_path))


def test_long_and_looping_ledger_paths_are_one_line(tmp_path):
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    reads = {"long": run_cli("ledger", "/tmp/" + "x" * 5000 + ".sqlite"),
             "loop": run_cli("ledger", str(loop)),
             "loop-validate": run_cli(*ARGS, "--ledger", str(loop)),
             "escape": run_cli("ledger", str(tmp_path / "a\x1b[31mred.sqlite"))}
    _assert_answered(reads)
    assert all(p.returncode == 2 for p in reads.values()), {k: p.stderr for k, p in reads.items()}
    assert "\x1b" not in reads["escape"].stderr
