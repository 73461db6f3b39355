"""`clearance design --family optimal`: the written table checked by an independent programme,
accepted by every --rule-file command, the high-reliability case and what a budget can show."""

import json

import pytest

from clearance.rulefile import load_rule_file
from clearance.stats import BoundaryRule
from tests.cli.helpers import (
    assert_decided,
    assert_exit_says_decision,
    assert_matches_output_schema,
    assert_one_line_error,
    run_cli,
    run_json,
)
from tests.stats.test_optimal import table_oc


@pytest.fixture(scope="module")
def optimal_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("optimal") / "optimal.toml"
    code, payload = run_json("design", "--family", "optimal", "--max-budget", "171", "--out", str(out))
    assert code == 0, payload
    return out, payload


def test_written_table_meets_the_issue_by_an_independent_programme(optimal_file):
    out, d = optimal_file
    assert_matches_output_schema(d)
    text = out.read_text()
    assert 'rule = "boundary"' in text and "approve_max_failures = [" in text
    rule, design = load_rule_file(out)
    assert isinstance(rule, BoundaryRule) and design["family"] == "optimal" and design["feasible"] is True
    far, en0 = table_oc(rule.approve_max_failures, rule.reject_min_failures, 0.95)
    power, en1 = table_oc(rule.approve_max_failures, rule.reject_min_failures, 0.99)
    assert far <= 0.05 and power >= 0.8 and en1 <= 78.94 and en0 <= 36.0
    assert far == pytest.approx(d["false_approval_rate"], abs=1e-12) and en1 == pytest.approx(d["expected_rollouts"]["p1"])
    assert d["lower_bound"] == pytest.approx(78.16, abs=0.01) and 0 <= d["above_lower_bound"] < 0.01
    # The recorded design: p0, α, p1 and power beside the table, for the report.
    assert (rule.p0, rule.alpha, rule.p1, rule.power) == (0.95, 0.05, 0.99, 0.8)
    assert d["separation"]["smallest_p1_any_test"] < 0.99


COMMANDS = (["oc", "--p", "0.95", "0.99"], ["plan"], ["plan", "--assume-p", "0.99", "--target-approval", "0.8"],
            ["predict", "--successes", "20", "--trials", "20"], ["sequential", "--outcomes", "1" * 80],
            ["posterior", "--successes", "9", "--trials", "10"], ["boundary", "--trials", "100"])


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: c[0])
def test_every_rule_file_command_accepts_the_boundary_file(optimal_file, cmd):
    out, d = optimal_file
    proc = run_cli(*cmd, "--rule-file", str(out), "--json")
    assert proc.returncode in (0, 1, 3), proc.stderr
    payload = json.loads(proc.stdout)
    if isinstance(payload.get("decision"), str):  # a command that decides exits with its decision
        assert_exit_says_decision(proc.returncode, payload)
    payload = json.loads(proc.stdout)
    assert_matches_output_schema(payload)
    assert payload["rule"]["rule"] == "boundary"
    if cmd[0] == "oc":
        assert payload["rows"][0]["approve"] == pytest.approx(d["false_approval_rate"], abs=1e-15)
        assert payload["rows"][1]["expected_rollouts"] == pytest.approx(d["expected_rollouts"]["p1"], abs=1e-9)
    if cmd[0] == "sequential":  # 80 safe rollouts: the table approves at the first n with a(n) ≥ 0
        rule = load_rule_file(out)[0]
        first = min(n for n, a in enumerate(rule.approve_max_failures, start=1) if a >= 0)
        assert payload["decision"] == "approve" and payload["stopping_time"] == first


def test_validate_under_the_table_records_q_and_says_what_decided(optimal_file, tmp_path):
    out, _ = optimal_file
    ledger = tmp_path / "l.sqlite"
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--rule-file", str(out), "--workers", "1",
                   "--ledger", str(ledger))
    assert_decided(proc)
    assert "decided by" in proc.stdout and "boundary table" in proc.stdout
    code, v = run_json("validate", "--controller", "tuned-heuristic", "--rule-file", str(out), "--workers", "1",
                       "--ledger", str(ledger), "--resume")
    assert v["rule"]["rule"] == "boundary" and 0 <= v["approval_probability"] <= 1
    rule = load_rule_file(out)[0]
    assert v["decision"] == rule.decide(v["successes"], v["trials"]).value
    report = tmp_path / "report.html"
    assert run_cli("report", str(ledger), "--out", str(report), "--stills", "0").returncode == 0
    assert "boundary table" in report.read_text()
    assert_one_line_error(run_cli("validate", "--controller", "tuned-heuristic", "--rule-file", str(out),
                                  "--calibrate-alpha", "0.05"), 2, "--calibrate-alpha with a bayes rule")


def test_high_reliability_case_prints_its_table_and_both_expectations():
    proc = run_cli("design", "--family", "optimal", "--p0", "0.99", "--p1", "0.999", "--max-budget", "1000")
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "Boundary table" in out and "approve if F ≤ a(n)" in out
    line = next(x for x in out.splitlines() if x.startswith("E[N | 0.99] = "))
    e0, e1 = (float(part.split("= ")[1]) for part in line.split(", "))
    assert e0 < 110 and e1 < 1.01 * 287.02
    assert "fixed N = 473" in out


def test_a_budget_that_cannot_show_the_requirement_says_so():
    proc = run_cli("design", "--family", "optimal", "--p0", "0.999", "--p1", "0.9999", "--max-budget", "2000")
    assert proc.returncode == 3, proc.stderr
    assert "no test shows p ≥ 0.999" in " ".join(proc.stdout.split()) and "2,995" in proc.stdout
    code, d = run_json("design", "--p0", "0.99", "--p1", "0.999", "--max-budget", "2000", "--family", "sprt")
    assert d["separation"]["smallest_p1_any_test"] < 0.999  # "can I show 0.999 against 0.99 with 2,000?": yes


def test_sprt_family_and_minimize_both():
    code, d = run_json("design", "--family", "sprt", "--max-budget", "300")
    assert_matches_output_schema(d)
    assert code == 0 and d["rule_name"] == "sprt" and d["false_approval_rate"] <= 0.05 and d["power"] >= 0.8
    code, b = run_json("design", "--family", "optimal", "--max-budget", "171", "--minimize", "both")
    assert code == 0 and b["minimize"] == "both"
    assert b["lower_bound"] <= 0.5 * (b["expected_rollouts"]["p0"] + b["expected_rollouts"]["p1"])
    code, bayes = run_json("design", "--max-budget", "171", "--minimize", "p0")
    assert code == 0 and bayes["requirements"]["objective"] == "en-p0"


@pytest.mark.parametrize("args,fragment", [
    (["--minimize", "p0", "--objective", "en-p1"], "either --objective or --minimize"),
    (["--family", "optimal", "--objective", "max-n"], "--minimize p1|p0|both with --family optimal"),
    (["--family", "optimal", "--search-prior"], "--search-prior with --family bayes only"),
    (["--family", "optimal", "--max-budget", "6000"], "max budget ≤ 5000"),
])
def test_design_refusals(args, fragment):
    assert_one_line_error(run_cli("design", *args), 2, fragment)


def test_rule_table_form_is_read(tmp_path):
    f = tmp_path / "table.toml"
    f.write_text('[rule]\nrule = "boundary"\np0 = 0.95\nmax_rollouts = 3\n'
                 'approve_max_failures = [-1, -1, 0]\nreject_min_failures = [1, 1, 1]\n')
    code, oc = run_json("oc", "--rule-file", str(f), "--p", "0.95")
    assert code == 0 and oc["rows"][0]["approve"] == pytest.approx(0.95 ** 3)
