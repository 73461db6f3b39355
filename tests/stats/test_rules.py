import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

import clearance.stats as cs
from clearance.errors import InvalidInputError
from clearance.stats import (
    BayesianRule,
    BetaPrior,
    ClopperPearsonRule,
    Decision,
    EmpiricalRule,
    SPRTRule,
    SuccessRunRule,
    approval_probability,
    run_sequential,
)

ALL_RULES = [
    BayesianRule(),
    BayesianRule(p0=0.9, tau_accept=0.9, tau_reject=0.1, prior=BetaPrior(2, 0.5), min_rollouts=5, max_rollouts=60),
    EmpiricalRule(0.95, 100),
    ClopperPearsonRule(0.95, 0.9, 80),
    SuccessRunRule(0.95, 0.95),
    SPRTRule(0.95, 0.99, 0.05, 0.1, max_rollouts=120),
]


@pytest.mark.parametrize("rule", ALL_RULES, ids=repr)
def test_thresholds_match_brute_force(rule):
    # The bisection lattice must equal evaluating the rule at every (n, S).
    th = rule.thresholds()
    for n in range(1, rule.max_rollouts + 1):
        codes = rule.decide_array(np.arange(n + 1), np.full(n + 1, n))
        approve = np.flatnonzero(codes == 1)
        reject = np.flatnonzero(codes == -1)
        assert th.approve_min[n] == (approve[0] if approve.size else n + 1)
        assert th.reject_max[n] == (reject[-1] if reject.size else -1)
        # monotone shape: approve region is a suffix, reject region a prefix
        if approve.size:
            assert np.array_equal(approve, np.arange(approve[0], n + 1))
        if reject.size:
            assert np.array_equal(reject, np.arange(0, reject[-1] + 1))


def test_bayes_rule_scalar_decisions():
    rule = BayesianRule()
    for n in range(1, 101):
        for s in range(n + 1):
            q = approval_probability(s, n, 0.95)
            want = Decision.CONTINUE
            if n >= 30:
                want = Decision.APPROVE if q >= 0.95 else Decision.REJECT if q <= 0.05 else Decision.CONTINUE
            assert rule.decide(s, n) is want


def test_no_decision_before_min_rollouts():
    rule = BayesianRule()
    assert rule.decide(0, 29) is Decision.CONTINUE
    assert rule.decide(0, 30) is Decision.REJECT


def test_success_run_size():
    # n = ⌈ln(1−C)/ln R⌉: ln(0.05)/ln(0.95) = 58.4 → 59; ln(0.1)/ln(0.9) = 21.85 → 22.
    assert SuccessRunRule(0.95, 0.95).max_rollouts == 59
    assert SuccessRunRule(0.9, 0.9).max_rollouts == 22
    assert SuccessRunRule(0.5, 0.75).max_rollouts == 2  # exactly 2, not rounded up to 3


def test_clopper_pearson_lower_bound_reference():
    # Reference: scipy.stats.binomtest's exact one-sided interval.
    rule = ClopperPearsonRule(0.9, 0.95, 50)
    for s in (0, 10, 45, 49, 50):
        ref = sps.binomtest(s, 50, alternative="greater").proportion_ci(0.95, method="exact").low
        assert rule.lower_bound(np.array(s), 50) == pytest.approx(ref, abs=1e-12)


def test_empirical_rule_boundary():
    rule = EmpiricalRule(0.95, 100)
    assert rule.decide(95, 100) is Decision.APPROVE
    assert rule.decide(94, 100) is Decision.REJECT
    assert rule.decide(50, 99) is Decision.CONTINUE


def test_sprt_thresholds_by_hand():
    rule = SPRTRule(0.95, 0.99, 0.05, 0.1, max_rollouts=200)
    up = math.log(0.9 / 0.05)
    step = math.log(0.99 / 0.95)
    # all safe: approve at the first n with n·ln(p1/p0) ≥ ln((1−β)/α)
    assert run_sequential(rule, [1] * 200).stopping_time == math.ceil(up / step)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"p0": 1.5}, "expected p0 in (0, 1), got 1.5"),
        ({"tau_accept": 0}, "expected tau-accept in (0, 1), got 0"),
        ({"tau_reject": 1}, "expected tau-reject in (0, 1), got 1"),
        ({"tau_reject": 0.95, "tau_accept": 0.9}, "expected tau-reject < tau-accept = 0.9, got 0.95"),
        ({"min_rollouts": 0}, "expected min rollouts to be an integer ≥ 1, got 0"),
        ({"min_rollouts": 200}, "expected min rollouts ≤ max rollouts = 100, got 200"),
        ({"max_rollouts": 2.5}, "expected max rollouts to be an integer ≥ 1, got 2.5"),
    ],
)
def test_bad_rule_parameters(kwargs, message):
    with pytest.raises(InvalidInputError, match=re.escape(message)):
        BayesianRule(**kwargs)


def test_sprt_bad_parameters():
    with pytest.raises(InvalidInputError, match=re.escape("expected sprt p1 > p0 = 0.95, got 0.9")):
        SPRTRule(p0=0.95, p1=0.9)


def test_sequential_stops_and_ignores_the_rest():
    result = run_sequential(BayesianRule(), [1] * 20 + [0] * 20 + [1] * 60)
    assert result.decision is Decision.REJECT
    assert result.stopping_time == 30
    assert (result.successes, result.failures) == (20, 10)
    assert result.outcomes_ignored == 70
    assert [st.n for st in result.trajectory] == list(range(1, 31))


def test_sequential_runs_out_of_outcomes():
    result = run_sequential(BayesianRule(), [1] * 40)
    assert result.decision is Decision.CONTINUE
    assert result.stopping_time is None


def test_sequential_undecided_at_horizon():
    # 96 % safe forever: q stays in the continuation region; stops at N_max.
    y = ([1] * 24 + [0]) * 4
    result = run_sequential(BayesianRule(), y)
    assert result.decision is Decision.CONTINUE
    assert result.stopping_time == 100


def test_sequential_rejects_bad_outcomes():
    with pytest.raises(InvalidInputError, match=re.escape("expected outcome 2 to be 0 or 1, got 2")):
        run_sequential(BayesianRule(), [1, 2])


@settings(max_examples=60, deadline=None)
@given(y=st.lists(st.integers(0, 1), min_size=1, max_size=150))
def test_sequential_matches_step_by_step(y):
    rule = BayesianRule()
    result = run_sequential(rule, y)
    s = 0
    for n, yi in enumerate(y[: rule.max_rollouts], start=1):
        s += yi
        d = rule.decide(s, n)
        if d is not Decision.CONTINUE:
            assert (result.decision, result.stopping_time) == (d, n)
            return
    assert result.decision is Decision.CONTINUE


@pytest.mark.parametrize(("call", "message"), [
    (lambda: cs.fixed_n_test(0.95, 1.5, 0.99, 0.8), "alpha in (0, 1)"),
    (lambda: cs.fixed_n_test(0.95, 0.05, 0.99, 0.8, limit=0), "limit"),
    (lambda: cs.fixed_n_test(0.95, 0.05, 0.95, 0.8), "p1 > p0 = 0.95"),
    (lambda: cs.success_run_length(1.5, 0.9), "reliability in (0, 1)"),
    (lambda: cs.success_run_length(0.9, 1.0), "confidence in (0, 1)"),
    (lambda: cs.monte_carlo_operating_characteristics(
        BayesianRule(), 0.9, 0, np.random.default_rng(0)), "replications to be an integer ≥ 1"),
])
def test_entry_points_refuse_what_their_docstrings_say(call, message):
    """Each documented ``Raises: InvalidInputError`` holds (these three once returned a
    wrong number or a ValueError traceback)."""
    with pytest.raises(InvalidInputError, match=re.escape(message)):
        call()
