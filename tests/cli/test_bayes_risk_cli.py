"""``clearance design --family bayes-risk``: the rule of least expected loss, written as a table
every command accepts, with its exact OC and its loss beside the paper's rule and the optimal test."""

from tests.cli.helpers import assert_matches_output_schema, assert_one_line_error, run_cli, run_json

COSTS = ("--cost-per-rollout", "0.0005", "--loss-approve", "1", "--loss-reject", "0.2", "--max-budget", "120")


def test_the_bayes_risk_design_is_the_cheapest_and_every_command_takes_it(tmp_path):
    out = tmp_path / "risk.toml"
    code, d = run_json("design", "--family", "bayes-risk", *COSTS, "--out", str(out))
    assert code == 0 and d["rule_name"] == "boundary" and d["feasible"]
    assert_matches_output_schema(d)
    losses = d["expected_loss_compared"]
    assert losses["bayes-risk (this design)"] == d["expected_loss"] == min(losses.values())
    assert d["costs"] == {"per_rollout": 0.0005, "false_approval": 1.0, "false_rejection": 0.2}
    # Decided by N_max: nothing is left undecided.
    assert all(row["undecided"] == 0 for row in d["operating_characteristics"])
    text = out.read_text()
    assert 'family = "bayes-risk"' in text and "expected_loss" in text
    proc = run_cli("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", "p0.99",
                   "--rule-file", str(out), "--workers", "1", "-q")
    assert proc.returncode in (0, 1) and "boundary table" in proc.stdout  # a table decides by N_max
    assert run_cli("oc", "--rule-file", str(out), "--p-grid", "0.9:1:0.05").returncode == 0


def test_it_needs_its_three_costs():
    assert_one_line_error(run_cli("design", "--family", "bayes-risk", "--loss-approve", "1"), 2, "--cost-per-rollout")
    assert_one_line_error(run_cli("design", "--family", "bayes-risk", "--cost-per-rollout", "-1", "--loss-approve", "1",
                                  "--loss-reject", "1"), 2, "cost per rollout")
