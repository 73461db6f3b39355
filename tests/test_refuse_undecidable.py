"""A rule that cannot approve is refused before the first rollout, through every door: the CLI,
the API, the SB3 callback and select — naming the smallest N_max that can."""

from __future__ import annotations

import pytest

import clearance
from clearance.cli import main
from clearance.errors import InvalidInputError
from clearance.stats import BayesianRule, BetaPrior
from clearance.stats.boundary import check_can_approve, first_approval, smallest_approving_horizon


def test_the_all_safe_path_is_the_first_approval_by_brute_force():
    # A second method: every (n, S) of the lattice, not only S = n.
    import numpy as np

    for rule in (BayesianRule(max_rollouts=150), BayesianRule(p0=0.9, tau_accept=0.99, min_rollouts=5, max_rollouts=150),
                 BayesianRule(prior=BetaPrior(0.5, 2.0), min_rollouts=1, max_rollouts=150)):
        approving = [n for n in range(1, 151) if any(rule.decide(s, n).value == "approve" for s in range(n + 1))]
        assert first_approval(rule) == approving[0]
        assert first_approval(rule.with_max_rollouts(approving[0] - 1)) is None
        assert smallest_approving_horizon(rule.with_max_rollouts(approving[0] - 1)) == approving[0]
    # The closed form of the paper's rule under Beta(1, 1): q(n, n) = 1 − p0^(n+1) ≥ τ_A.
    for p0, tau in ((0.95, 0.95), (0.9, 0.99), (0.99, 0.9)):
        n = int(np.ceil(np.log(1 - tau) / np.log(p0) - 1 - 1e-12))
        rule = BayesianRule(p0=p0, tau_accept=tau, tau_reject=0.01, min_rollouts=1, max_rollouts=1000)
        assert smallest_approving_horizon(rule) == max(n, 1)


def test_fixed_campaigns_decide_only_at_n_max():
    rule = BayesianRule(min_rollouts=10, max_rollouts=60)
    assert first_approval(rule, fixed=True) == 60
    check_can_approve(rule, fixed=True)
    with pytest.raises(InvalidInputError, match="the smallest N_max that can is 58"):
        check_can_approve(BayesianRule(min_rollouts=10, max_rollouts=57), fixed=True)


def test_validate_refuses_an_n_max_that_cannot_approve(capsys):
    assert main(["validate", "--controller", "tuned-heuristic", "--max-rollouts", "40", "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "smallest N_max that can is 58" in err and "q = 0.8779" in err, err
    assert main(["validate", "--controller", "tuned-heuristic", "--max-rollouts", "40", "--fixed", "--workers", "1",
                 "--ledger", "/nonexistent-dir/l.sqlite"]) == 2  # refused before anything, the ledger too
    with pytest.raises(InvalidInputError, match="smallest N_max that can is 58"):
        clearance.validate("tuned-heuristic", max_rollouts=40)


def test_allow_no_approval_runs_a_measurement(capsys):
    code = main(["validate", "--controller", "tuned-heuristic", "--conditions", "nominal", "--max-rollouts", "6",
                 "--fixed", "--workers", "1", "--allow-no-approval", "--quiet"])
    assert code == 3 and "INCONCLUSIVE" in capsys.readouterr().out
    verdict = clearance.validate("tuned-heuristic", conditions="nominal", max_rollouts=6, fixed=True, workers=1,
                                 allow_no_approval=True)
    assert verdict.decision == "continue" and verdict.trials == 6


def test_the_callback_refuses_before_training_and_its_defaults_can_approve():
    pytest.importorskip("stable_baselines3")
    from clearance.integrations.sb3 import ClearanceCallback

    ClearanceCallback(every=1000)  # the defaults: 100 rollouts, fixed — 100/100 approves
    with pytest.raises(InvalidInputError, match="smallest N_max that can is 58"):
        ClearanceCallback(every=1000, rollouts=50)
    with pytest.raises(InvalidInputError, match="alpha"):
        ClearanceCallback(every=1000, select=True, alpha=2)
    with pytest.raises(InvalidInputError, match="power"):
        ClearanceCallback(every=1000, power=0)
