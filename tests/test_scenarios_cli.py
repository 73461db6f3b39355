"""Scenario suites and named regimes as a user meets them: conditions files of ``[[scenario]]`` tables
(a mixture G), ``--regimes scenarios``, the shipped examples judged against a controller that
solves the task and one that does not, audit and report of a mixture campaign."""

from __future__ import annotations

import clearance
from tests.cli.helpers import assert_matches_output_schema, assert_one_line_error, run_cli, run_json

EXPERT = "demo:bc-expert2-ppo-250k"


def _calibration_suite(tmp_path, unfit: float = 0.85, weight: float = 0.2):
    """The issue's case on the calibration domain: one regime at ``unfit`` carrying ``weight`` of G."""
    path = tmp_path / "suite.toml"
    rest = (1 - weight) / 3
    path.write_text(f'name = "suite"\n[[scenario]]\nname = "unfit"\nweight = {weight}\nconditions = {{ capability = {unfit} }}\n'
                    + "".join(f'[[scenario]]\nname = "fit {k}"\nweight = {rest}\nconditions = {{ capability = 0.99 }}\n'
                              for k in range(3)))
    return path


def test_named_regimes_approve_on_average_and_reject_in_the_worn_regime():
    code, out = run_json("validate", "--controller", EXPERT, "--conditions", "example:lander_engine_regimes",
                         "--regimes", "scenarios", "--fixed", "--max-rollouts", "400")
    assert_matches_output_schema(out)
    r = out["regimes"]
    assert out["decision"] == "approve" and (code, r["decision"], r["blocking"]) == (1, "reject", "worn engine")
    assert r["labels"] == ["healthy engine", "worn engine"] and sum(r["trials"]) == 400
    assert r["homogeneity_p"] < 1e-6 and r["effective_rollouts"] < 40  # the regimes differ: far fewer than 400


def test_the_scenario_suite_passes_a_lander_and_fails_random_pushes():
    code, out = run_json("validate", "--controller", EXPERT, "--conditions", "example:lander_scenarios",
                         "--regimes", "scenarios", "--fixed", "--max-rollouts", "200")
    assert out["decision"] == "approve" and out["regimes"]["decision"] != "reject"
    assert code == {"approve": 0, "continue": 3}[out["regimes"]["decision"]]  # the exit code is the regimes' decision
    trials = out["regimes"]["trials"]
    assert len(trials) == 7 and max(trials) - min(trials) <= 1  # run in turn: 200 rollouts, 28 or 29 each
    code, out = run_json("validate", "--controller", "random", "--conditions", "example:lander_scenarios",
                         "--regimes", "scenarios")
    assert code == 1 and out["decision"] == out["regimes"]["decision"] == "reject"


def test_the_regime_rule_rejects_the_issues_unfit_regime_the_average_hides(tmp_path):
    verdict = clearance.validate("candidate-1", domain="calibration", conditions=_calibration_suite(tmp_path),
                                 workers=1, fixed=True, max_rollouts=300, regimes="scenarios")
    assert verdict.regimes.blocking == "unfit" and verdict.deployment_decision == "reject"
    # Each row's regime is its seed tree's: the unfit one's rows are those drawn at capability 0.85.
    unfit = [r for r in verdict.rollouts if r.conditions["capability"] == 0.85]
    assert verdict.regimes.trials[0] == len(unfit)


def test_a_mixture_campaign_audits_clean_and_reports_each_scenario(tmp_path):
    ledger, page = tmp_path / "l.db", tmp_path / "r.html"
    run_cli("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions",
            str(_calibration_suite(tmp_path)), "--workers", "1", "--fixed", "--max-rollouts", "120", "--ledger",
            str(ledger), "-q")
    audit = run_cli("audit", str(ledger))
    assert audit.returncode == 0 and "AUDIT CLEAN" in audit.stdout
    assert run_cli("report", str(ledger), "--out", str(page), "--regimes", "scenarios").returncode == 0
    assert "<b>unfit</b>" in page.read_text()
    resumed = run_json("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions",
                       str(_calibration_suite(tmp_path)), "--workers", "1", "--fixed", "--max-rollouts", "120",
                       "--ledger", str(ledger), "--resume", "--regimes", "scenarios")[1]
    assert resumed["rollouts_computed_now"] == 0 and resumed["regimes"]["trials"][0] > 0


def test_regimes_scenarios_needs_scenario_tables(tmp_path):
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--regimes", "scenarios", "--ledger",
                   str(tmp_path / "l.db"))
    assert_one_line_error(proc, 2, "[[scenario]]")
    assert not (tmp_path / "l.db").exists()


def test_a_search_over_a_suite_is_refused_with_one_line(tmp_path):
    proc = run_cli("falsify", "--domain", "calibration", "--controller", "candidate-1", "--conditions",
                   str(_calibration_suite(tmp_path)), "--workers", "1", "--budget", "20")
    assert_one_line_error(proc, 2, "product distribution")


def test_without_overdispersion_nothing_is_said(tmp_path):
    path = tmp_path / "same.toml"
    path.write_text("".join(f'[[scenario]]\nname = "s{k}"\nconditions = {{ capability = 0.99 }}\n' for k in range(4)))
    argv = ("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", str(path),
            "--workers", "1", "--fixed", "--max-rollouts", "200", "--regimes", "scenarios")
    out = run_json(*argv)[1]
    assert out["regimes"]["homogeneity_p"] > 0.05 and out["regimes"]["effective_rollouts"] > 0.75 * 200
    assert "Overdispersion" not in run_cli(*argv).stdout  # said only where the χ² test finds the scenarios differ


def test_a_suite_run_in_turn_audits_clean(tmp_path):
    path, ledger = tmp_path / "cycle.toml", tmp_path / "l.db"
    path.write_text('allocation = "cycle"\n' + "".join(
        f'[[scenario]]\nname = "s{k}"\nconditions = {{ capability = {c} }}\n' for k, c in enumerate((0.9, 0.99, 0.999))))
    out = run_json("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", str(path),
                   "--workers", "2", "--fixed", "--max-rollouts", "60", "--ledger", str(ledger), "--regimes", "scenarios")[1]
    assert out["regimes"]["trials"] == [20, 20, 20]
    audit = run_cli("audit", str(ledger))
    assert audit.returncode == 0 and "AUDIT CLEAN" in audit.stdout
