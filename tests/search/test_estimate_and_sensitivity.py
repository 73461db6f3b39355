"""clearance estimate and sensitivity on a domain where the answers are known."""

import numpy as np
import pytest
from scipy.stats import norm

from clearance.errors import InvalidInputError
from clearance.evidence.ledger import Ledger
from clearance.search.estimate import estimate, recompute
from clearance.search.sensitivity import NUISANCE, sensitivity
from tests.search.threshold_domain import ThresholdDomain, settings


def true_failure_probability(limit: float, noise: float) -> float:
    """P(a + ε > limit), a ~ U(0, 1), ε ~ N(0, noise²), by quadrature."""
    a = np.linspace(0, 1, 200_001)
    return float(np.trapezoid(norm.sf((limit - a) / noise), a))


def test_importance_sampling_covers_the_truth_with_fewer_rollouts_than_plain_sampling(tmp_path):
    domain = ThresholdDomain(limit=0.98)
    truth = true_failure_probability(0.98, 0.01)
    result = estimate(settings(domain, seed=1, ledger=tmp_path / "l.db"), target_rse=0.1, budget=10_000)
    e = result.estimate
    assert result.target_reached and e.refusal is None
    assert e.confidence_interval[0] <= truth <= e.confidence_interval[1]
    assert result.gain > 3  # plain sampling needs (1 − p)/(p·0.1²) ≈ 4,900 rollouts; this spent ~1,200
    # Recomputed from the ledger alone: the same estimate.
    with Ledger(tmp_path / "l.db", create=False) as ledger:
        again = recompute(ledger.rollouts(result.campaign_id))
        assert ledger.campaign(result.campaign_id).mode == "estimate"
    assert again.estimate == e.estimate and again.standard_error == e.standard_error


def test_plain_monte_carlo_is_the_reference():
    domain = ThresholdDomain(limit=0.9)
    truth = true_failure_probability(0.9, 0.01)
    result = estimate(settings(domain, seed=2), method="mc", target_rse=0.15, budget=5000)
    lo, hi = result.estimate.confidence_interval
    assert lo <= truth <= hi and 0.8 < result.gain < 1.2


def test_where_importance_sampling_cannot_help_it_says_so():
    # Failure decided by the nuisance alone (q uniform from the noise stream): nothing in ζ to steer.
    domain = ThresholdDomain(limit=0.95, kind="random")
    result = estimate(settings(domain, seed=3), target_rse=0.2, budget=3000)
    assert result.gain is None or result.gain < 1.5
    assert result.note() is not None and ("gained" in result.note() or "no estimate" in result.note())


def test_too_few_failures_give_no_number():
    domain = ThresholdDomain(limit=5.0)  # never fails
    result = estimate(settings(domain), method="mc", budget=400)
    assert result.estimate.estimate is None and not result.target_reached


def test_bad_inputs_are_refused():
    with pytest.raises(InvalidInputError, match="estimation method"):
        estimate(settings(), method="importance", budget=10)
    with pytest.raises(InvalidInputError, match="subset simulation is not offered"):
        estimate(settings(), method="subset", budget=10)
    with pytest.raises(InvalidInputError, match="relative standard error"):
        estimate(settings(), target_rse=1.5)


def test_sobol_indices_find_the_only_driver():
    # Failure and margin depend on a alone (plus a little nuisance): a is the only driver.
    domain = ThresholdDomain(limit=0.7, noise=0.01)
    result = sensitivity(settings(domain, seed=4), base_samples=128)
    names = list(result.names)
    assert names == ["a", "b", "c", NUISANCE]
    for s in (result.margin, result.failure):
        assert s is not None
        assert s.total[0] > 0.9 and s.first[0] > 0.8
        assert s.total_interval[0][0] > 0.7
        assert all(s.total[i] < 0.05 for i in (1, 2))
    assert result.margin.total[3] < 0.05  # the nuisance moves q by 0.01 only


def test_sobol_indices_see_the_nuisance_when_it_decides():
    domain = ThresholdDomain(limit=0.5, kind="random")
    result = sensitivity(settings(domain, seed=5), base_samples=64)
    assert result.margin.total[3] > 0.9 and all(result.margin.total[i] < 0.1 for i in range(3))


def test_the_design_reuses_the_nuisance_and_audits_clean(tmp_path):
    from clearance.audit import audit_ledger

    path = tmp_path / "s.db"
    result = sensitivity(settings(ThresholdDomain(), seed=6, ledger=path), base_samples=8)
    block = 3 + 3
    first = result.results[:block]
    # A, B, AB_a, AB_b, AB_c share A's nuisance (its env seed), the last row B's.
    assert [r.seed for r in first] == [first[0].seed, first[1].seed, first[0].seed, first[0].seed, first[0].seed,
                                       first[1].seed]
    with pytest.raises(InvalidInputError, match="power of 2"):
        sensitivity(settings(), base_samples=12)
    audit = audit_ledger(path, sample=None, workers=1)
    assert audit.clean and len(audit.checked) == len(result.results)


def test_an_estimate_that_ends_while_adapting_says_what_it_spent(tmp_path):
    # The budget ran out during adaptation: it said "NO ESTIMATE after 0 rollouts (0 failures)"
    # although every rollout spent (and its failures) was in the ledger.
    domain = ThresholdDomain(limit=0.98)
    result = estimate(settings(domain, seed=1, ledger=tmp_path / "l.db"), target_rse=0.1, budget=400, stage_size=200)
    d = result.to_json()
    assert d["estimate"] is None and d["spent"] == 400 == result.spent
    assert d["failures_seen"] == sum(not r.safe for r in result.results) > 0
    assert d["spending"].startswith(f"400 rollouts spent ({d['failures_seen']} failures) in 2 stages, 2 adapting")
    with Ledger(tmp_path / "l.db", create=False) as ledger:
        assert len(list(ledger.rollouts(result.campaign_id))) == 400


def test_estimate_options_are_refused_before_any_rollout(tmp_path, capsys):
    from clearance.cli import main

    ledger = tmp_path / "l.db"
    assert main(["estimate", "--controller", "tuned-heuristic", "--confidence", "1.5", "--ledger", str(ledger)]) == 2
    assert "confidence level in (0, 1)" in capsys.readouterr().err and not ledger.exists()
    assert main(["estimate", "--controller", "tuned-heuristic", "--method", "subset"]) == 2
    assert "expected one of" in capsys.readouterr().err  # offered only where it runs: not in --help's choices


def test_rerunning_the_failures_says_how_much_any_proposal_over_zeta_could_gain(tmp_path):
    """Where ζ decides (failure iff a + ε > 0.98, ε tiny) a failure's ζ fails again nearly always:
    the bound is far above what the proposal achieved; where the nuisance alone decides, a failure's
    ζ fails again as rarely as any ζ, and the estimate says no proposal over ζ can gain much."""
    decided = estimate(settings(ThresholdDomain(limit=0.98), seed=1, ledger=tmp_path / "l.db"), target_rse=0.1,
                       budget=10_000, rerun_failures=10)
    g = decided.proposal_gain
    assert g is not None and g.refail_rate > 0.5 and g.upper_bound >= decided.gain and g.ml_gain > 3
    assert decided.reruns == 10 * g.failures and decided.to_json()["proposal_gain"]["reruns_each"] == 10
    with Ledger(tmp_path / "l.db", create=False) as ledger:
        rows = list(ledger.rollouts(decided.campaign_id))
        again = recompute(rows)
    assert sum(1 for r in rows if r.extra["search"]["stage"] == "rerun") == decided.reruns
    assert again.estimate == decided.estimate.estimate  # the re-runs are not in the estimate
    nuisance = estimate(settings(ThresholdDomain(limit=0.9, kind="random"), seed=3), method="mc", target_rse=0.2,
                        budget=3000, rerun_failures=20)
    assert nuisance.proposal_gain.upper_bound_high < 2.0
    assert "no proposal over ζ can gain much" in nuisance.note()


def test_the_cli_prints_what_a_proposal_could_gain(tmp_path):
    from tests.cli.helpers import run_cli

    proc = run_cli("estimate", "--domain", "tests.search.threshold_domain:ThresholdDomain", "--controller", "zero",
                   "--method", "mc", "--budget", "1200", "--rerun-failures", "5", "--workers", "1")
    assert "what a proposal over ζ can gain" in proc.stdout, proc.stdout + proc.stderr
