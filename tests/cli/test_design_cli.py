"""`clearance design`, rule files everywhere, and what the OC output says beside τ_A."""

import json

import pytest

from clearance.rulefile import load_rule_file
from clearance.stats import BayesianRule, SPRTRule, false_approval_rate
from tests.cli.helpers import assert_exit_says_decision, assert_one_line_error, run_cli, run_json

FAST = ["--max-budget", "300"]


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    out = tmp_path_factory.mktemp("design") / "rule.toml"
    code, payload = run_json("design", *FAST, "--out", str(out))
    assert code == 0, payload
    return out, payload


def test_design_json_contract_and_rule_file(designed):
    out, d = designed
    for key in ("rule", "false_approval_rate", "power", "expected_rollouts", "fixed_n_equivalent", "searched"):
        assert key in d
    assert set(d["rule"]) == {"tau_accept", "tau_reject", "min_rollouts", "max_rollouts", "prior_alpha", "prior_beta"}
    assert d["false_approval_rate"] <= 0.05 and d["power"] >= 0.8
    assert d["expected_rollouts"]["p1"] <= 0.75 * d["fixed_n_equivalent"]["rollouts"]
    rule, design = load_rule_file(out)
    assert isinstance(rule, BayesianRule) and design["alpha"] == 0.05 and design["feasible"] is True
    assert false_approval_rate(rule) == pytest.approx(d["false_approval_rate"], abs=1e-15)


def test_rule_file_is_used_by_oc_and_validate(designed):
    out, d = designed
    code, oc = run_json("oc", "--rule-file", str(out), "--p", "0.95", "0.99")
    assert code == 0
    assert oc["rows"][0]["approve"] == pytest.approx(d["false_approval_rate"], abs=1e-15)
    assert oc["rows"][1]["approve"] == pytest.approx(d["power"], abs=1e-15)
    code, v = run_json("validate", "--controller", "tuned-heuristic", "--rule-file", str(out), "--workers", "1")
    assert v["rule"]["tau_accept"] == d["rule"]["tau_accept"] and v["rule"]["max_rollouts"] == d["rule"]["max_rollouts"]
    for cmd in (["boundary", "--trials", "50"], ["predict", "--successes", "20", "--trials", "20"],
                ["plan"], ["sequential", "--outcomes", "1111111111"], ["posterior", "--successes", "9", "--trials", "10"]):
        proc = run_cli(*cmd, "--rule-file", str(out), "--json")
        assert proc.returncode in (0, 1, 3), (cmd, proc.stderr)
        payload = json.loads(proc.stdout)
        if isinstance(payload.get("decision"), str):  # a command that decides exits with its decision
            assert_exit_says_decision(proc.returncode, payload)
        assert json.loads(proc.stdout)


def test_rule_file_with_rule_options_is_refused(designed):
    out, _ = designed
    assert_one_line_error(run_cli("oc", "--rule-file", str(out), "--tau-accept", "0.9", "--p", "0.9"), 2,
                          "expected either --rule-file or --tau-accept")


def test_design_refuses_to_overwrite_before_searching(designed, tmp_path):
    out, _ = designed
    before = out.read_bytes()
    assert_one_line_error(run_cli("design", *FAST, "--out", str(out)), 2, "--force")
    assert out.read_bytes() == before
    assert_one_line_error(run_cli("design", *FAST, "--out", str(tmp_path / "missing" / "r.toml")), 2,
                          "an existing directory")
    assert run_cli("design", *FAST, "--out", str(out), "--force").returncode == 0


def test_design_that_cannot_be_met_is_exit_3_with_the_closest(tmp_path):
    code, d = run_json("design", "--max-budget", "50")
    assert code == 3 and d["feasible"] is False
    assert d["false_approval_rate"] <= 0.05 < 0.8 - d["power"] + 0.05
    proc = run_cli("design", "--max-budget", "50")
    assert "No design in the budget meets the requirements" in proc.stdout


@pytest.mark.parametrize(("text", "fragment"), [
    ("rule = 'bayes'\ntau_acept = 0.9\n", "tau_acept"),
    ("rule = 'magic'\n", "rule among"),
    ("rule = 'bayes'\ntau_accept = 1.5\n", "tau-accept in (0, 1)"),
    ("not toml [", "valid TOML"),
    # Boundary tables (clearance design --family optimal) and the [rule] table form.
    ('rule = "boundary"\np0 = 0.95\napprove_max_failures = [0, 0]\nreject_min_failures = [1]\n',
     "reject_min_failures of length 2"),
    ('rule = "boundary"\np0 = 0.95\napprove_max_failures = [1]\nreject_min_failures = [1]\n', "a(n) < r(n)"),
    ('rule = "boundary"\np0 = 0.95\napprove_max_failures = ["0"]\nreject_min_failures = [1]\n', "integer"),
    ('rule = "boundary"\np0 = 0.95\napprove_max_failures = 0\nreject_min_failures = [1]\n', "non-empty list"),
    ('[rule]\nrule = "boundary"\np0 = 0.95\ncolour = 3\n', "only rule parameters in the [rule] table"),
    ('p0 = 0.9\n[rule]\nrule = "bayes"\np0 = 0.95\n', "each rule parameter once"),
])
def test_bad_rule_files_are_one_line(tmp_path, text, fragment):
    f = tmp_path / "r.toml"
    f.write_text(text)
    assert_one_line_error(run_cli("oc", "--rule-file", str(f), "--p", "0.9"), 2, fragment)


def test_any_registered_rule_round_trips_through_a_rule_file(tmp_path):
    from clearance.rulefile import rule_file_text

    rule = SPRTRule(min_rollouts=20, max_rollouts=80)
    f = tmp_path / "sprt.toml"
    f.write_text(rule_file_text(rule))
    assert load_rule_file(f)[0] == rule


def test_oc_states_the_false_approval_rate_beside_tau():
    code, oc = run_json("oc", "--p", "0.95")
    fa = oc["false_approval"]
    assert fa["at_p0"] == pytest.approx(0.0783, abs=1e-4) and fa["exceeds_one_minus_tau_accept"] is True
    assert 0 < fa["at_p0_minus_0.01"] < fa["at_p0"]
    text = run_cli("oc", "--p", "0.95").stdout.replace("\n", " ")
    assert "It exceeds 1 − τ_A" in text and "clearance design" in text


def test_sprt_honours_min_rollouts_and_unused_options_are_not_checked():
    code, oc = run_json("oc", "--rule", "sprt", "--max-rollouts", "10", "--p", "0.99")
    assert code == 0 and oc["rule"]["min_rollouts"] == 1
    code, oc = run_json("oc", "--rule", "sprt", "--min-rollouts", "25", "--p", "0.99")
    assert oc["rule"]["min_rollouts"] == 25
    assert oc["rows"][0]["approve"] == pytest.approx(
        __import__("clearance.stats", fromlist=["x"]).operating_characteristics(
            SPRTRule(min_rollouts=25), [0.99]).approve[0])
    assert_one_line_error(run_cli("oc", "--rule", "empirical", "--tau-accept", "0.9", "--p", "0.9"), 2,
                          "options the empirical rule uses")


def test_success_run_saving_is_against_the_common_horizon():
    code, oc = run_json("oc", "--rule", "success-run", "--max-rollouts", "200", "--p", "0.95")
    row = oc["rows"][0]
    assert oc["saving_horizon"] == 200 and row["saving"] == pytest.approx(1 - row["expected_rollouts"] / 200)


def test_validate_calibrate_alpha_and_inconclusive():
    code, v = run_json("validate", "--controller", "tuned-heuristic", "--max-rollouts", "100", "--min-rollouts", "30",
                       "--calibrate-alpha", "0.05", "--workers", "1")
    cal = v["calibration"]
    assert cal["false_approval_rate"] <= 0.05 and cal["tau_accept"] == v["rule"]["tau_accept"]
    assert cal["given_tau_accept"] == 0.95
    if v["decision"] == "continue":
        assert code == 3 and v["inconclusive"] is True
    code, v = run_json("validate", "--controller", "tuned-heuristic", "--max-rollouts", "5", "--allow-no-approval", "--min-rollouts", "5",
                       "--workers", "1")
    assert (code, v["decision"], v["inconclusive"]) == (3, "continue", True)
