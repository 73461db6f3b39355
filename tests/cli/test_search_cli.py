"""falsify, estimate and sensitivity from the command line: outputs, exit codes, refusals."""


import pytest

from tests.cli.helpers import (
    assert_decided,
    assert_exit_says_decision,
    assert_matches_output_schema,
    assert_one_line_error,
    run_cli,
    run_json,
)

SPREAD = """name = "spread"
base = "p0.95"
[conditions]
capability = {uniform = [0.9, 1.0]}
"""


@pytest.fixture
def spread(tmp_path):
    path = tmp_path / "spread.toml"
    path.write_text(SPREAD)
    return str(path)


def _args(spread, *more):
    return ("--domain", "calibration", "--controller", "candidate-1", "--conditions", spread, "--workers", "1", *more)


def test_falsify_finds_records_and_emits(tmp_path, spread):
    ledger, stress = tmp_path / "l.db", tmp_path / "stress.toml"
    code, out = run_json("falsify", *_args(spread, "--budget", "200", "--ledger", str(ledger), "--method", "cem",
                                           "--emit-conditions", str(stress)))
    assert code == 0 and out["command"] == "falsify" and out["failures"] > 0
    assert_matches_output_schema(out)
    assert out["modes"][0]["replay"].startswith(f"clearance replay {ledger}")
    assert stress.is_file() and "truncnormal" in stress.read_text()
    # The emitted conditions validate like any file; the search campaign is no evidence.
    code, verdict = run_json("validate", "--domain", "calibration", "--controller", "candidate-1", "--conditions",
                             str(stress), "--max-rollouts", "50", "--allow-no-approval", "--workers", "1")
    assert verdict["conditions"].endswith("-stress") and verdict["trials"] >= 1
    assert_exit_says_decision(code, verdict)
    proc = run_cli("validate", *_args(spread, "--ledger", str(ledger), "--resume"))
    assert_one_line_error(proc, 2, "no approval evidence")
    code, cmp = run_json("compare", str(ledger))
    assert code == 0 and cmp["campaigns"][0]["evidence"] is False and cmp["campaigns"][0]["rank"] is None
    assert_matches_output_schema(cmp)
    proc = run_cli("report", str(ledger), "--out", str(tmp_path / "r.html"))
    html = (tmp_path / "r.html").read_text()
    assert proc.returncode == 0 and "Not approval evidence" in html
    # Each mode's replay command is in the report as the CLI printed it; the banner's code is readable.
    first = out["modes"][0]
    assert f"clearance replay {ledger} --campaign 1 --index {first['most_likely_member']}" in html
    assert ".banner code{" in html
    # An existing --emit-conditions file is never overwritten without --force.
    proc = run_cli("falsify", *_args(spread, "--budget", "20", "--emit-conditions", str(stress)))
    assert_one_line_error(proc, 2, "--emit-conditions")


def test_a_budget_that_finds_nothing_exits_3(tmp_path):
    path = tmp_path / "safe.toml"
    path.write_text('base = "p0.95"\n[conditions]\ncapability = {uniform = [0.99999, 1.0]}\n')
    proc = run_cli("falsify", "--domain", "calibration", "--controller", "candidate-1", "--conditions", str(path),
                   "--budget", "30", "--workers", "1")
    assert proc.returncode == 3 and "NO FAILURE FOUND" in proc.stdout and "not evidence of safety" in proc.stdout


def test_estimate_and_sensitivity_json(spread):
    code, out = run_json("estimate", *_args(spread, "--method", "mc", "--budget", "600", "--target-rse", "0.3"))
    assert code == (0 if out["target_reached"] else 3) and out["command"] == "estimate"
    assert_matches_output_schema(out)
    code, out = run_json("sensitivity", *_args(spread, "--base-samples", "16"))
    assert code == 0 and out["outputs"]["margin"]["indices"][0]["parameter"] in ("capability", "nuisance (seeds, noise)")
    assert_matches_output_schema(out)


@pytest.mark.parametrize("args,fragment", [
    (("falsify", "--budget", "0"), "budget"),
    (("falsify", "--method", "annealing"), "--method"),
    (("estimate", "--target-rse", "2"), "relative standard error"),
    (("sensitivity", "--base-samples", "12"), "power of 2"),
])
def test_bad_input_is_one_line(spread, args, fragment):
    proc = run_cli(args[0], *_args(spread, *args[1:]))
    assert_one_line_error(proc, 2, fragment)


def test_every_parameter_fixed_is_refused():
    proc = run_cli("falsify", "--domain", "calibration", "--controller", "candidate-1", "--budget", "10")
    assert_one_line_error(proc, 2, "random parameter")


def test_what_each_search_prints_is_what_it_found(spread):
    """The human output of falsify, estimate and sensitivity, read from their typed results,
    says the numbers ``--json`` gives for the same run."""
    falsify = ("falsify", *_args(spread, "--budget", "60", "--method", "cem"))
    _, out = run_json(*falsify)
    text = " ".join(run_cli(*falsify).stdout.split())  # as read: the console wraps long lines
    assert f"{out['failures']} FAILURES in {out['rollouts']} rollouts (cem)" in text
    first = out["modes"][0]
    assert f"rollout {first['most_likely_member']}" in text and first["constraint"] in text
    assert "(run with --ledger to replay the rollouts found)" in text

    estimate = ("estimate", *_args(spread, "--method", "mc", "--budget", "400", "--target-rse", "0.3"))
    _, out = run_json(*estimate)
    text = " ".join(run_cli(*estimate).stdout.split())
    lo, hi = out["confidence_interval"]
    assert f"P(fail) ≈ {out['estimate']:.3g} [{lo:.3g}, {hi:.3g}] (95% interval)" in text
    assert f"failures {out['failures']}, effective failures {out['effective_failures']:.1f}" in text

    sensitivity = ("sensitivity", *_args(spread, "--base-samples", "16"))
    _, out = run_json(*sensitivity)
    text = " ".join(run_cli(*sensitivity).stdout.split())
    assert f"Sobol' indices from {out['rollouts']} rollouts (base samples 16" in text
    top = out["outputs"]["margin"]["indices"][0]
    assert f"{top['parameter']} {top['first']:.3f} [{top['first_interval'][0]:.3f}" in text
    assert f"{top['total']:.3f}" in text


def test_a_report_or_an_export_verifies_only_the_campaigns_it_shows(tmp_path, spread, monkeypatch):
    """The Sobol' section of a validation campaign's report is the newest sensitivity search of
    the same controller, G and spec; finding it verifies that campaign's chain and no other (a
    study renders one report per checkpoint over one ledger: verifying every chain for each
    report made the study's rendering grow with the square of its ledger). An export of one
    campaign verifies that one."""
    from clearance.evidence import ledger as ledger_module
    from clearance.report.html import write_report

    ledger = str(tmp_path / "l.db")
    validate = ("validate", "--fixed", "--max-rollouts", "40", "--allow-no-approval", "--ledger", ledger)
    for controller in ("candidate-1", "candidate-2"):
        args = ("--domain", "calibration", "--controller", controller, "--conditions", spread, "--workers", "1")
        assert_decided(run_cli(*validate, *args))
        assert run_cli("sensitivity", *args, "--base-samples", "16", "--ledger", ledger).returncode == 0
    # campaigns: 1 validate candidate-1, 2 its sensitivity, 3 validate candidate-2, 4 its sensitivity
    verified: list[int] = []
    real = ledger_module.verify_campaign
    monkeypatch.setattr(ledger_module, "verify_campaign", lambda led, c: (verified.append(c.id), real(led, c))[1])
    html = write_report(ledger, tmp_path / "r.html", 3).read_text()
    assert "Sobol' indices (campaign 4," in html and "(campaign 2," not in html
    assert sorted(set(verified)) == [3, 4]
    verified.clear()
    export = tmp_path / "rows.csv"
    assert run_cli("ledger", ledger, "--export", str(export), "--campaign", "1").returncode == 0 and export.is_file()
    assert verified == [1]
