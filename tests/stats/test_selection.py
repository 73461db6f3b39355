"""Selection among k candidates: the family-wise bound, the allocation, and the guarantees measured
on the calibration domain (repeated campaigns against the exact operating characteristics)."""

import numpy as np
import pytest

from clearance.domains.calibration import bernoulli_outcomes
from clearance.errors import InvalidInputError
from clearance.rollout.seeds import candidate_master_seed
from clearance.stats import BayesianRule, Decision, false_approval_rate, operating_characteristics, optimal_test
from clearance.stats.selection import (
    Allocation,
    CandidateEvidence,
    family_wise_bound,
    per_candidate_alpha,
    simulate_selection,
    spending_alpha,
)
from clearance.study import calibration as cal


@pytest.fixture(scope="module")
def rule_k20():
    return optimal_test(p0=0.95, alpha=per_candidate_alpha(0.05, 20), p1=0.99, power=0.8, max_rollouts=300).rule


def test_bounds():
    assert per_candidate_alpha(0.05, 20) == pytest.approx(0.0025)
    assert sum(spending_alpha(0.05, j) for j in range(1, 10_000)) < 0.05
    rule = BayesianRule()
    assert family_wise_bound(rule, 3) == pytest.approx(3 * false_approval_rate(rule))
    assert family_wise_bound(rule, 100) == 1.0
    with pytest.raises(InvalidInputError, match="goal among"):
        Allocation(rule, goal="fastest")


def test_allocation_prefers_the_candidate_likeliest_to_approve_per_rollout(rule_k20):
    a = Allocation(rule_k20)
    evidence = [CandidateEvidence(34, 36), CandidateEvidence(56, 56), CandidateEvidence()]
    assert a.next(evidence) == 1
    # Turns end at 1, 2, 4, 8, 16, then every batch (10); one a budget cut short is finished first.
    assert [a.boundary_after(n) for n in (0, 1, 2, 3, 8, 16, 25, 26)] == [1, 2, 4, 4, 16, 26, 26, 36]
    assert a.turn(CandidateEvidence(25, 25)) == 1
    assert a.next([CandidateEvidence(56, 56), CandidateEvidence(24, 25)]) == 1
    # Ties go to the lowest index: the order is deterministic.
    assert a.next([CandidateEvidence(), CandidateEvidence()]) == 0
    # A hopeless candidate is set aside, never given more rollouts.
    hopeless = [CandidateEvidence(20, 30), CandidateEvidence()]
    assert a.next(hopeless) == 1 and hopeless[0].set_aside
    done = [CandidateEvidence(10, 12, Decision.REJECT), CandidateEvidence(90, 90, Decision.APPROVE)]
    assert a.finished(done) and a.chosen(done) == 1


def _select_at(rule, k, p, repetitions, seed):
    allocation = Allocation(rule)
    approved = 0
    for r in range(repetitions):
        masters = [candidate_master_seed(seed + r, j) for j in range(k)]
        chosen, _, _ = simulate_selection(allocation, k, lambda j, a, b, m=masters: (cal.cached_draws(m[j], a, b) < p))
        approved += chosen is not None
    return approved


def test_family_wise_false_approval_with_20_candidates_at_p0(rule_k20):
    """k = 20 candidates all exactly at p0: select stays at α (its interval reaches below α), while
    validating each with the paper's rule and taking the first approve is far above it.
    (150 repetitions here; bench/calibration.py runs 10,000: study/calibration/README.md.)"""
    reps = 150
    approved = _select_at(rule_k20, 20, 0.95, reps, seed=4242)
    lo, hi = cal.interval(approved, reps)
    assert lo <= 0.05 and approved / reps < 0.1
    assert family_wise_bound(rule_k20, 20) <= 0.05
    naive = cal.first_of_k_row(BayesianRule(), 20, 0.95, cal.Streams(20 * 300, 100, seed=77), "naive")
    assert naive["interval_99_low"] > 0.6 and naive["exact_within_interval"]


@pytest.fixture(scope="module")
def streams():
    return cal.Streams(2000, 171)


def test_observed_approval_frequencies_lie_within_their_99_percent_interval_of_the_exact_oc(streams):
    rules = {"paper": BayesianRule(), "optimal": optimal_test(max_rollouts=171).rule}
    rows = cal.approval_rows(rules, (0.90, 0.93, 0.95, 0.97, 0.99), streams)
    assert len(rows) == 10 and all(r["exact_within_interval"] for r in rows), \
        [r for r in rows if not r["exact_within_interval"]]


def test_the_interval_check_can_fail(streams):
    """A rule judged at the wrong p is caught: the check is not vacuous."""
    rule = BayesianRule()
    hits = streams.approvals(rule, 0.97)
    lo, hi = cal.interval(hits, 2000)
    assert not lo <= float(operating_characteristics(rule, [0.95]).approve[0]) <= hi


def test_streams_are_the_calibration_domains_draws():
    assert np.array_equal(bernoulli_outcomes(5, 50, 0.9), (cal.draws(5, 0, 50) < 0.9).astype(np.int8))
    assert np.array_equal(cal.cached_draws(9, 60, 130), cal.draws(9, 60, 130))


def test_reliability_under_the_rules_own_prior_is_calibrated():
    rows = cal.reliability_rows(BayesianRule(), (0.0, 1.0), 4000, 0.95, bins=2)
    assert rows and sum(r["campaigns_in_bin"] for r in rows) > 50
    for r in rows:  # the fraction with p ≥ p0 among approvals at q ≈ x is x
        assert r["interval_99_low"] <= r["mean_q"] <= r["interval_99_high"], r
