"""Bad input of the hostile kind ends in one line and exit 2, with nothing lost (issue 11 item 8).

Refusals run in this process (``run_cli``: the exit code and both streams as a user sees them);
input that attacks the process itself — nesting past the recursion limit, a zip bomb, a FIFO
that would block, a second writer — runs in its own."""

import json
import os
import zipfile

import pytest

from tests.cli.helpers import assert_decided, assert_one_line_error, run_cli, run_process

FAST = ["--max-rollouts", "5", "--allow-no-approval", "--min-rollouts", "5", "--workers", "1"]


@pytest.mark.parametrize(("args", "fragment"), [
    (["validate", "--controller", "tuned-heuristic", "--seed", str(2**63), *FAST], "[0, 2**63)"),
    (["posterior", "--successes", "3", "--trials", "4", "--prior-beta", "1e300"], "prior beta ≤"),
    (["oc", "--p-grid", "0.9:1:5e-324"], "at most 100000 points"),
    (["oc", "--p", "0.9", "--max-rollouts", "10000000"], "max rollouts ≤ 100000"),
    (["plan", "--max-rollouts", "10000000"], "max rollouts ≤ 100000"),
    (["boundary", "--trials", "5", "--max-rollouts", "10000000"], "max rollouts ≤ 100000"),
    (["predict", "--successes", "1", "--trials", "1", "--max-rollouts", "10000000"], "max rollouts ≤ 100000"),
    (["oc", "--rule", "success-run", "--p0", "0.999999", "--p", "0.9"], "success run of ≤"),
    (["validate", "--controller", "tuned-heuristic", "--campaign", "3", *FAST], "--campaign only with --resume"),
])
def test_hostile_numbers_are_one_line(args, fragment):
    assert_one_line_error(run_cli(*args, timeout=60), 2, fragment)


def _nested(depth: int) -> str:
    return "[" * depth + "]" * depth


def test_deep_nesting_is_one_line(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text("x = " + _nested(5000) + "\n")
    assert_one_line_error(run_process("validate", "--controller", "tuned-heuristic", "--spec", str(spec), *FAST), 2,
                          "nested")
    policy = tmp_path / "policy"
    policy.mkdir()
    (policy / "policy.json").write_text(_nested(100_000))
    (policy / "policy.npz").write_bytes(b"")
    assert_one_line_error(run_process("validate", "--controller", str(policy), *FAST), 2, "nested")


def test_a_zip_bomb_is_refused_before_it_is_inflated(tmp_path):
    bomb = tmp_path / "bomb.zip"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("data", b" " * (80 << 20))  # 80 MiB of spaces: a few hundred KB deflated
        zf.writestr("policy.pth", b"x")
    assert bomb.stat().st_size < 1 << 20
    assert_one_line_error(run_process("validate", "--controller", f"sb3:{bomb}", *FAST), 2, "inflates to ≤ 64 MiB")


@pytest.fixture
def ledger(tmp_path):
    path = tmp_path / "l.sqlite"
    proc = run_cli("validate", "--controller", "tuned-heuristic", *FAST, "--ledger", str(path))
    assert_decided(proc)
    return path


def test_outputs_never_overwrite_evidence(ledger, tmp_path):
    before = ledger.read_bytes()
    for args in (["report", str(ledger), "--out", str(ledger)],
                 ["report", str(ledger), "--out", str(ledger), "--force"],
                 ["ledger", str(ledger), "--export", str(ledger)],
                 ["replay", str(ledger), "--index", "0", "--out", str(ledger), "--force"]):
        assert_one_line_error(run_cli(*args), 2, "other than the ledger")
    assert ledger.read_bytes() == before
    other = tmp_path / "other.html"
    other.write_text("keep me")
    assert_one_line_error(run_cli("report", str(ledger), "--out", str(other)), 2, "--force")
    assert other.read_text() == "keep me"
    assert run_cli("report", str(ledger), "--out", str(other), "--force", "--stills", "0").returncode == 0
    assert_one_line_error(run_cli("report", str(ledger), "--out", str(tmp_path / "no" / "r.html")), 2,
                          "an existing directory")
    assert_one_line_error(run_cli("report", str(ledger), "--out", str(tmp_path)), 2, "a file path")
    assert_one_line_error(run_cli("report", str(ledger), "--out", "/proc/clearance-report.html"), 2,
                          "a writable path")


def test_a_second_writer_through_a_symlink_is_refused(ledger, tmp_path):
    import fcntl

    link = tmp_path / "link.sqlite"
    link.symlink_to(ledger)
    with open(str(ledger) + ".lock", "a") as fh:  # another process writing the real file
        fcntl.lockf(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        pid = os.fork()
        if pid == 0:  # the child holds nothing: it asks clearance through the link
            proc = run_process("validate", "--controller", "tuned-heuristic", *FAST, "--ledger", str(link), "--resume")
            os._exit(0 if proc.returncode == 2 and "locked by another" in proc.stderr else 1)
        _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0


def test_a_fifo_is_not_a_ledger(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    assert_one_line_error(run_process("validate", "--controller", "tuned-heuristic", *FAST, "--ledger", str(fifo),
                                  timeout=30), 2, "FIFO")


@pytest.mark.parametrize(("table", "column", "value"), [("campaigns", "rule_json", "{bad"),
                                                        ("rollouts", "flags_json", "[unclosed")])
def test_invalid_json_in_a_ledger_is_one_line(ledger, table, column, value):
    import sqlite3

    with sqlite3.connect(ledger) as conn:
        conn.execute(f"UPDATE {table} SET {column} = ?", (value,))
    for args in (["ledger", str(ledger)], ["report", str(ledger), "--out", str(ledger) + ".html"]):
        assert_one_line_error(run_cli(*args), 2, "untampered ledger")


def test_json_out_is_the_verdict_written_whole(tmp_path):
    out = tmp_path / "verdict.json"
    proc = run_cli("validate", "--controller", "tuned-heuristic", *FAST, "--json", "--json-out", str(out))
    assert json.loads(out.read_text()) == json.loads(proc.stdout)
    assert not list(tmp_path.glob(".*.tmp"))
    assert_one_line_error(run_cli("validate", "--controller", "tuned-heuristic", *FAST, "--json-out",
                                  str(tmp_path / "missing" / "v.json")), 2, "an existing directory")


def test_no_output_flag_writes_over_a_ledger_or_an_existing_file(ledger, tmp_path):
    """One output policy for every flag that writes: never a ledger (not with --force, not through a
    hard link), never an existing file without --force."""
    import os

    before = ledger.read_bytes()
    twin = tmp_path / "twin.sqlite"
    os.link(ledger, twin)
    for target in (ledger, twin):
        for args in (["validate", "--controller", "tuned-heuristic", *FAST, "--json-out", str(target)],
                     ["validate", "--controller", "tuned-heuristic", *FAST, "--json-out", str(target), "--force"],
                     ["design", "--max-budget", "200", "--out", str(target), "--force"]):
            assert_one_line_error(run_cli(*args), 2, "not a ledger")
    assert ledger.read_bytes() == before
    verdict = tmp_path / "verdict.json"
    verdict.write_text("{}")
    assert_one_line_error(run_cli("validate", "--controller", "tuned-heuristic", *FAST, "--json-out", str(verdict)),
                          2, "--force")
    assert verdict.read_text() == "{}"
    assert_decided(run_cli("validate", "--controller", "tuned-heuristic", *FAST, "--json-out", str(verdict), "--force"))
    assert json.loads(verdict.read_text())["command"] == "validate"
