"""``validate --real-outcomes``: simulated and real trials judged together on the real system,
the exit code the real decision's, the same through the API; bad real outcomes refused first."""

import json

import pytest

import clearance
from tests.cli.helpers import assert_matches_output_schema, assert_one_line_error, run_cli, run_json

ARGS = ("--domain", "calibration", "--controller", "candidate-1", "--conditions", "p0.99", "--workers", "1")
VOLATILE = {"wall_seconds", "rollouts_computed_now", "rollouts_computed", "steps"}  # look-ahead varies


def _real(tmp_path, safe, name="real.jsonl"):
    path = tmp_path / name
    path.write_text("".join(json.dumps({"safe": s}) + "\n" for s in safe))
    return path


@pytest.mark.parametrize("safe, decision, code", [([True] * 60, "approve", 0), ([True] * 8 + [False] * 2, "continue", 3),
                                                  ([True] * 20 + [False] * 10, "reject", 1)])
def test_the_real_decision_is_the_exit_code(tmp_path, safe, decision, code):
    real = _real(tmp_path, safe)
    got, out = run_json("validate", *ARGS, "--real-outcomes", str(real))
    assert_matches_output_schema(out)
    assert out["decision"] == "approve"  # the simulated campaign's own
    r = out["real"]
    assert (got, r["decision"]) == (code, decision)
    assert (r["real_trials"], r["real_successes"]) == (len(safe), sum(safe))
    assert 0.0 < r["discount_mean"] < 1.0 and r["model"] == "normalized power prior"
    # One pipeline: the API gives the same verdict, and the same deployment decision.
    verdict = clearance.validate("candidate-1", domain="calibration", conditions="p0.99", workers=1,
                                 real_outcomes=real)
    assert {k: v for k, v in verdict.to_dict().items() if k not in VOLATILE} == \
        {k: v for k, v in out.items() if k not in VOLATILE}
    assert verdict.deployment_decision == decision
    assert clearance.validate("candidate-1", domain="calibration", conditions="p0.99", workers=1,
                              real_outcomes=safe).real == verdict.real
    proc = run_cli("validate", *ARGS, "--real-outcomes", str(real))
    assert f"REAL {decision.upper()}" in proc.stdout


def test_a_shifted_real_system_is_not_approved_on_simulation_alone(tmp_path):
    """Fit in simulation (p = 0.99), unfit on the real system (p = 0.85 here, 30 trials with 5
    failures): the campaign approves, the real decision does not."""
    real = _real(tmp_path, [True] * 25 + [False] * 5)
    code, out = run_json("validate", *ARGS, "--real-outcomes", str(real))
    assert out["decision"] == "approve" and out["real"]["decision"] != "approve" and code != 0
    assert out["real"]["approval_probability"] < 0.5 and out["real"]["discount_mean"] < 0.5


def test_bad_real_outcomes_are_refused_before_any_rollout(tmp_path):
    ledger = tmp_path / "l.db"
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"safe": true}\n{"safe": "perhaps"}\n')
    assert_one_line_error(run_cli("validate", *ARGS, "--ledger", str(ledger), "--real-outcomes", str(bad)), 2, "line 2")
    assert not ledger.exists()
    assert_one_line_error(run_cli("validate", *ARGS, "--real-outcomes", str(tmp_path / "none")), 2, "real outcomes")
    assert_one_line_error(run_cli("validate", *ARGS, "--real-outcomes", "/dev/zero"), 2, "real outcomes")
    assert_one_line_error(run_cli("validate", *ARGS, "--real-outcomes", str(_real(tmp_path, [True])),
                                  "--sim-discount-prior", "1"), 2, "C,D")
    assert_one_line_error(run_cli("validate", *ARGS, "--real-outcomes", str(_real(tmp_path, [True])),
                                  "--sim-discount-prior", "1,1000"), 2, "≤ 100")
    with pytest.raises(clearance.errors.InvalidInputError, match="booleans"):
        clearance.validate("candidate-1", domain="calibration", real_outcomes=[1, 2])


def test_a_boundary_table_has_no_thresholds_for_the_real_decision(tmp_path):
    table = tmp_path / "table.toml"
    assert run_cli("design", "--family", "optimal", "--max-budget", "171", "--out", str(table)).returncode == 0
    real = _real(tmp_path, [True] * 10)
    proc = run_cli("validate", *ARGS, "--rule-file", str(table), "--real-outcomes", str(real),
                   "--ledger", str(tmp_path / "l.db"))
    assert_one_line_error(proc, 2, "bayes rule")
    assert not (tmp_path / "l.db").exists()


def test_the_api_refuses_a_boundary_table_with_real_outcomes_before_any_rollout(tmp_path):
    from clearance.stats import optimal_test

    table = optimal_test(max_rollouts=60).rule
    with pytest.raises(clearance.errors.InvalidInputError, match="bayes rule"):
        clearance.validate("candidate-1", domain="calibration", conditions="p0.99", rule=table, workers=1,
                           real_outcomes=[True] * 5, ledger=tmp_path / "l.db")
    assert not (tmp_path / "l.db").exists()
