import math
import subprocess
import sys

import pytest

from clearance.stats import BayesianRule, false_approval_rate
from tests.cli.helpers import CLEARANCE, assert_one_line_error, run_cli, run_json


def test_posterior_json_contract():
    code, out = run_json("posterior", "--successes", "98", "--trials", "100")
    assert code == 3
    for key in ("successes", "failures", "trials", "posterior_alpha", "posterior_beta", "posterior_mean",
                "posterior_variance", "credible_interval", "p0", "approval_probability",
                "false_approval_risk", "decision"):
        assert key in out
    assert (out["posterior_alpha"], out["posterior_beta"]) == (99, 3)
    assert out["decision"] == "continue"
    assert out["approval_probability"] + out["false_approval_risk"] == pytest.approx(1)


def test_posterior_exit_codes():
    assert run_cli("posterior", "--successes", "100", "--trials", "100").returncode == 0
    assert run_cli("posterior", "--successes", "80", "--trials", "100").returncode == 1
    assert run_cli("posterior", "--successes", "97", "--trials", "100").returncode == 3


def test_posterior_table_is_readable():
    proc = run_cli("posterior", "--successes", "100", "--trials", "100")
    assert "APPROVE" in proc.stdout and "approval probability" in proc.stdout


def test_python_dash_m():
    proc = subprocess.run([sys.executable, "-m", "clearance", "posterior", "--successes", "1", "--trials", "1",
                           "--json"], capture_output=True, text=True)
    assert proc.returncode == 3 and '"decision": "continue"' in proc.stdout


def test_sequential_contract(tmp_path):
    code, out = run_json("sequential", "--outcomes", "1" * 20 + "0" * 20)
    assert code == 1
    assert out["decision"] == "reject" and out["stopping_time"] == 30
    assert len(out["trajectory"]) == 30
    assert set(out["trajectory"][0]) >= {"n", "successes", "approval_probability"}
    f = tmp_path / "y.txt"
    f.write_text("1" * 99 + "\n1\n")
    code, out = run_json("sequential", "--outcomes-file", str(f))
    assert code == 0 and out["decision"] == "approve"
    # all safe: approve at the first n ≥ 30 with 1 − 0.95^(n+1) ≥ 0.95
    assert out["stopping_time"] == math.ceil(math.log(0.05) / math.log(0.95) - 1)


def test_oc_contract_and_false_approval_rate():
    code, out = run_json("oc", "--p-grid", "0.9:1.0:0.01")
    assert code == 0
    assert len(out["rows"]) == 11
    assert out["rows"][-1]["p"] == pytest.approx(1.0)
    assert set(out["rows"][0]) >= {"p", "approve", "reject", "undecided", "expected_rollouts"}
    code, out = run_json("oc", "--p", "0.97", "--stopping-time")
    pmf = out["rows"][0]["stopping_time_pmf"]
    assert len(pmf) == 100 and abs(sum(pmf) - 1) < 1e-9 and sum(pmf[:29]) == 0
    assert abs(sum((n + 1) * x for n, x in enumerate(pmf)) - out["rows"][0]["expected_rollouts"]) < 1e-9
    assert out["false_approval_rate"] == pytest.approx(false_approval_rate(BayesianRule()))


@pytest.mark.parametrize("rule", ["empirical", "clopper-pearson", "success-run", "sprt"])
def test_oc_comparators(rule):
    code, out = run_json("oc", "--rule", rule, "--p", "0.9", "0.99")
    assert code == 0 and out["rule"]["rule"] == rule
    assert out["rows"][1]["approve"] > out["rows"][0]["approve"]


def test_boundary_contract():
    code, out = run_json("boundary", "--trials", "100")
    assert code == 0
    assert out["min_successes_to_approve"] == 99
    assert len(out["rows"]) == 101
    assert out["rows"][99]["decision"] == "approve" and out["rows"][98]["decision"] == "continue"


def test_predict_contract():
    code, out = run_json("predict", "--successes", "30", "--trials", "30")
    assert code == 0
    assert out["approve"] + out["reject"] + out["undecided"] == pytest.approx(1)


def test_plan():
    code, out = run_json("plan", "--assume-p", "0.99", "--target-approval", "0.8")
    assert code == 0 and out["smallest_max_rollouts"] == 123


def test_demo_runs():
    """Both checkpoints side by side, each with its verdict line; the exit code is the last one's."""
    import re

    proc = run_cli("demo")
    shown = re.findall(r"^(APPROVE|REJECT|CONTINUE|INCONCLUSIVE)\b", proc.stdout, re.M)
    assert len(shown) == 2, proc.stdout[:500]
    assert proc.returncode == {"APPROVE": 0, "REJECT": 1, "CONTINUE": 3, "INCONCLUSIVE": 3}[shown[-1]], proc.stderr
    assert "Reward and empirical success are not deployment readiness" in " ".join(proc.stdout.split())


BAD = [
    (["posterior", "--successes", "5", "--trials", "4"], "successes ≤ trials"),
    (["posterior", "--successes", "-1", "--trials", "4"], "-1"),
    (["posterior", "--successes", "1.5", "--trials", "4"], "'1.5'"),
    (["posterior", "--successes", "1", "--trials", "-4"], "-4"),
    (["posterior", "--successes", "1", "--trials", "4", "--p0", "1.2"], "p0 in (0, 1), got 1.2"),
    (["posterior", "--successes", "1", "--trials", "4", "--p0", "0"], "p0 in (0, 1), got 0"),
    (["posterior", "--successes", "1", "--trials", "4", "--tau-accept", "1"], "tau-accept"),
    (["posterior", "--successes", "1", "--trials", "4", "--tau-reject", "-0.1"], "tau-reject"),
    (["posterior", "--successes", "1", "--trials", "4", "--tau-reject", "0.96"], "tau-reject < tau-accept"),
    (["posterior", "--successes", "1", "--trials", "4", "--min-rollouts", "0"], "min rollouts"),
    (["posterior", "--successes", "1", "--trials", "4", "--min-rollouts", "101"], "min rollouts ≤ max rollouts"),
    (["posterior", "--successes", "1", "--trials", "4", "--prior-alpha", "0"], "prior alpha"),
    (["posterior", "--successes", "1", "--trials", "4", "--prior-beta", "-2"], "prior beta"),
    (["posterior", "--successes", "1", "--trials", "4", "--prior-beta", "inf"], "'inf'"),
    (["posterior", "--successes", "1", "--trials", "4", "--prior-alpha", "nan"], "'nan'"),
    (["posterior", "--successes", "1", "--trials", "4", "--p0", "abc"], "'abc'"),
    (["posterior", "--successes", "1"], "--trials"),
    (["sequential", "--outcomes", "1021"], "got '2'"),
    (["sequential", "--outcomes", ""], "at least one"),
    (["sequential", "--outcomes-file", "/nonexistent/y.txt"], "/nonexistent/y.txt"),
    (["oc", "--p-grid", "0.9:0.99"], "START:STOP:STEP"),
    (["oc", "--p-grid", "a:b:c"], "a:b:c"),
    (["oc", "--p-grid", "0.9:0.8:0.01"], "START ≤ STOP"),
    (["oc", "--p-grid", "0.9:1.1:0.01"], "inside [0, 1]"),
    (["oc", "--p-grid", "0.9:0.99:0"], "STEP > 0"),
    (["oc", "--p", "1.5"], "p in [0, 1], got 1.5"),
    (["oc", "--rule", "magic", "--p", "0.9"], "magic"),
    (["boundary", "--trials", "0"], "trials"),
    (["boundary", "--trials", "101"], "max rollouts = 100"),
    (["predict", "--successes", "31", "--trials", "30"], "successes ≤ trials"),
]


@pytest.mark.parametrize(("args", "fragment"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_one_line_exit_2(args, fragment):
    assert_one_line_error(run_cli(*args), 2, fragment)


def test_empty_and_binary_outcome_files(tmp_path):
    empty = tmp_path / "empty.txt"
    empty.write_text("  \n")
    assert_one_line_error(run_cli("sequential", "--outcomes-file", str(empty)), 2, "at least one")
    binary = tmp_path / "bin.txt"
    binary.write_bytes(b"\xff\xfe\x00")
    assert_one_line_error(run_cli("sequential", "--outcomes-file", str(binary)), 2, "readable outcomes file")


def test_console_script_exists():
    import os
    assert os.access(CLEARANCE, os.X_OK)
