"""``validate --regimes``: approval in every regime, as a user meets it — the README's lander example
(the average passes, the weak-engine regime does not), the calibration domain, refusals."""

import pytest

import clearance
from tests.cli.helpers import assert_matches_output_schema, assert_one_line_error, run_cli, run_json

LANDER = ("--controller", "demo:bc-expert2-ppo-250k", "--conditions", "example:lander_weak_engine", "--fixed",
          "--max-rollouts", "400")


def test_the_average_approves_and_the_weak_engine_regime_rejects():
    code, out = run_json("validate", *LANDER, "--regimes", "main_engine_gain:0.82")
    assert_matches_output_schema(out)
    assert out["decision"] == "approve"  # the paper's rule on the pooled rollouts
    r = out["regimes"]
    assert (code, r["decision"], r["blocking"]) == (1, "reject", "main_engine_gain < 0.82")
    assert sum(r["trials"]) == out["trials"] == 400 and r["fit"][1] > 0.99 > 0.05 > r["fit"][0]


@pytest.fixture(scope="module")
def sequential_by_g():
    """The guide's sequential command (rows drawn by G), run once for the tests that read it."""
    return run_json("validate", *(a for a in LANDER if a != "--fixed"), "--regimes", "main_engine_gain:0.82")


def test_without_fixed_the_campaign_stops_as_soon_as_the_weak_engine_regime_is_settled(sequential_by_g):
    """The guide's sequential command: the campaign stops on its regimes, long before N_max."""
    code, out = sequential_by_g
    assert_matches_output_schema(out)
    r = out["regimes"]
    assert (code, out["decision"], r["decision"], r["blocking"]) == (1, "reject", "reject", "main_engine_gain < 0.82")
    assert out["stopped_on_regimes"] == "main_engine_gain:0.82" and out["stopping_time"] == sum(r["trials"]) < 400
    assert out["approval_probability"] < 0.95  # the pooled rule had not approved when the regimes settled


def test_rows_allocated_to_the_weak_engine_bin_settle_it_sooner(sequential_by_g):
    """The guide's allocated command: half of each block goes to the weak engine's bin (its rows drawn
    from G given main_engine_gain < 0.82), which is settled unfit sooner than G's 12 % share allows."""
    args = [a for a in LANDER if a != "--fixed"]
    _, by_g = sequential_by_g
    code, out = run_json("validate", *args, "--regimes", "main_engine_gain:0.82", "--allocate", "least-settled")
    r = out["regimes"]
    assert (code, r["decision"], r["blocking"]) == (1, "reject", "main_engine_gain < 0.82")
    assert r["trials"][0] == r["trials"][1] and out["stopping_time"] < by_g["stopping_time"]


def test_a_controller_unfit_everywhere_is_rejected_in_every_regime():
    code, out = run_json("validate", "--controller", "random", "--conditions", "example:lander_weak_engine",
                         "--regimes", "main_engine_gain:0.82")
    assert code == 1 and out["decision"] == "reject" and out["regimes"]["decision"] == "reject"


def test_the_api_gives_the_same_regime_verdict(tmp_path):
    argv = ("--domain", "calibration", "--controller", "candidate-1", "--conditions", str(_mixed(tmp_path)),
            "--workers", "1", "--fixed", "--max-rollouts", "200", "--regimes", "capability:0.9")
    code, out = run_json("validate", *argv)
    verdict = clearance.validate("candidate-1", domain="calibration", conditions=str(_mixed(tmp_path)), workers=1,
                                 fixed=True, max_rollouts=200, regimes="capability:0.9")
    assert verdict.to_dict()["regimes"] == out["regimes"]
    assert verdict.deployment_decision == out["regimes"]["decision"] == "reject" and code == 1


def _mixed(tmp_path):
    path = tmp_path / "mixed.toml"
    path.write_text('base = "p0.95"\n[conditions]\ncapability = {uniform = [0.8, 1.0]}\n')
    return path


@pytest.mark.parametrize("regimes, fragment", [("wind", "PARAM:EDGES"), ("wind:", "PARAM:EDGES"),
                                               ("wind:8,4", "increasing"), ("wind:a", "PARAM:EDGES")])
def test_bad_regimes_are_refused_before_any_rollout(tmp_path, regimes, fragment):
    proc = run_cli("validate", "--controller", "tuned-heuristic", "--ledger", str(tmp_path / "l.db"),
                   "--regimes", regimes)
    assert_one_line_error(proc, 2, fragment)
    assert not (tmp_path / "l.db").exists()


def test_a_parameter_that_is_not_in_the_conditions_is_named(tmp_path):
    proc = run_cli("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", "p0.99",
                   "--workers", "1", "--regimes", "wind_power:4")
    assert_one_line_error(proc, 2, "wind_power")


def test_the_report_shows_each_regime_beside_the_pooled_posterior(tmp_path):
    ledger, page = tmp_path / "l.db", tmp_path / "r.html"
    run_cli("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", str(_mixed(tmp_path)),
            "--workers", "1", "--fixed", "--max-rollouts", "200", "--ledger", str(ledger), "-q")
    assert run_cli("report", str(ledger), "--out", str(page), "--regimes", "capability:0.9").returncode == 0
    html = page.read_text()
    assert "Every regime of capability: REJECT" in html and "<b>capability &lt; 0.9</b>" in html
    assert "all regimes as one" in html
    assert_one_line_error(run_cli("report", str(ledger), "--out", str(page), "--force", "--regimes", "capability"), 2,
                          "PARAM:EDGES")


def test_the_ci_summary_states_the_deployment_decision(tmp_path):
    summary = tmp_path / "summary.md"
    run_cli("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions", str(_mixed(tmp_path)),
            "--workers", "1", "--fixed", "--max-rollouts", "200", "--regimes", "capability:0.9", "--summary-md",
            str(summary), "-q")
    text = summary.read_text()
    assert "**Deployment decision: REJECT** in every regime of `capability`" in text and "| capability < 0.9 |" in text
