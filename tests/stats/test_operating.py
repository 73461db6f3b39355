import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from clearance.stats import (
    BayesianRule,
    BetaPrior,
    ClopperPearsonRule,
    EmpiricalRule,
    SPRTRule,
    SuccessRunRule,
    false_approval_rate,
    monte_carlo_operating_characteristics,
    operating_characteristics,
    predictive_probability,
    smallest_max_rollouts,
)

RULES = [
    BayesianRule(),
    BayesianRule(p0=0.9, tau_accept=0.9, tau_reject=0.2, min_rollouts=10, max_rollouts=50),
    EmpiricalRule(0.95, 100),
    ClopperPearsonRule(0.95, 0.95, 100),
    SuccessRunRule(0.95, 0.95),
    SPRTRule(0.95, 0.99, 0.05, 0.1, max_rollouts=100),
]


@pytest.mark.parametrize("rule", RULES, ids=repr)
def test_dp_agrees_with_monte_carlo(rule):
    # Independent method: a seeded Monte Carlo that calls the rule itself at every (n, S),
    # not its threshold table. Agreement within 4 standard errors.
    p = np.array([0.85, 0.93, 0.95, 0.97, 0.995])
    reps = 20_000
    exact = operating_characteristics(rule, p)
    mc = monte_carlo_operating_characteristics(rule, p, reps, np.random.default_rng(2026), evaluate_rule=True)
    for key in ("approve", "reject", "undecided"):
        e, m = getattr(exact, key), getattr(mc, key)
        se = np.sqrt(np.maximum(e * (1 - e), 1e-12) / reps)
        assert np.all(np.abs(e - m) <= 4 * se + 1e-12), key
    # E[N]: standard error from the exact stopping-time law.
    n = np.arange(rule.max_rollouts + 1)
    var = exact.stopping_time_pmf @ n**2 - exact.expected_rollouts**2
    se = np.sqrt(np.maximum(var, 1e-12) / reps)
    assert np.all(np.abs(exact.expected_rollouts - mc.expected_rollouts) <= 4 * se + 1e-9)


def test_fixed_n_rules_closed_form():
    # Closed form: a fixed-N rule's P(approve | p) is a binomial tail.
    p = np.linspace(0.8, 0.999, 9)
    oc = operating_characteristics(EmpiricalRule(0.95, 100), p)
    np.testing.assert_allclose(oc.approve, sps.binom.sf(94, 100, p), rtol=1e-10)
    np.testing.assert_allclose(oc.expected_rollouts, 100)
    oc = operating_characteristics(SuccessRunRule(0.95, 0.95), p)
    np.testing.assert_allclose(oc.approve, p**59, rtol=1e-10)
    # Success run stops at the first failure: E[N] = (1 − p^59) / (1 − p).
    np.testing.assert_allclose(oc.expected_rollouts, (1 - p**59) / (1 - p), rtol=1e-10)


def test_paper_rule_false_approval_rate():
    # The fact: about 0.078 at p → p0 for the paper's rule with N_max = 100.
    assert false_approval_rate(BayesianRule()) == pytest.approx(0.0783, abs=5e-4)


def test_probabilities_sum_to_one_and_pmf():
    rule = BayesianRule()
    oc = operating_characteristics(rule, np.linspace(0, 1, 41))
    np.testing.assert_allclose(oc.approve + oc.reject + oc.undecided, 1.0, atol=1e-12)
    np.testing.assert_allclose(oc.stopping_time_pmf.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(oc.stopping_time_pmf[:, : rule.min_rollouts] == 0)
    assert np.all(oc.expected_rollouts <= rule.max_rollouts + 1e-9)
    assert np.all(oc.expected_rollouts >= rule.min_rollouts - 1e-9)


@settings(max_examples=40, deadline=None)
@given(
    p0=st.floats(0.5, 0.99),
    tau=st.tuples(st.floats(0.01, 0.49), st.floats(0.51, 0.99)),
    n_min=st.integers(1, 20),
    extra=st.integers(0, 60),
    a0=st.floats(0.2, 3),
    b0=st.floats(0.2, 3),
)
def test_oc_properties(p0, tau, n_min, extra, a0, b0):
    rule = BayesianRule(p0, tau[1], tau[0], BetaPrior(a0, b0), n_min, n_min + extra)
    p = np.linspace(0, 1, 26)
    oc = operating_characteristics(rule, p)
    np.testing.assert_allclose(oc.approve + oc.reject + oc.undecided, 1.0, atol=1e-10)
    assert np.all(oc.expected_rollouts <= rule.max_rollouts + 1e-9)
    # Monotone in p: P(approve) non-decreasing, P(reject) non-increasing.
    assert np.all(np.diff(oc.approve) >= -1e-12)
    assert np.all(np.diff(oc.reject) <= 1e-12)


def test_predictive_matches_monte_carlo():
    # Independent method: draw p from the posterior, then outcomes, run the rule onward.
    rule = BayesianRule()
    s0, n0 = 38, 40
    pp = predictive_probability(rule, s0, n0)
    rng = np.random.default_rng(2026)
    reps = 20_000
    p = rng.beta(1 + s0, 1 + n0 - s0, size=reps)
    y = rng.random((reps, rule.max_rollouts - n0)) < p[:, None]
    s = s0 + np.cumsum(y, axis=1)
    n = np.arange(n0 + 1, rule.max_rollouts + 1)
    codes = rule.decide_array(s, np.broadcast_to(n, s.shape))
    decided = codes != 0
    first = np.where(decided.any(axis=1), decided.argmax(axis=1), s.shape[1] - 1)
    final = codes[np.arange(reps), first]
    for value, est in ((1, pp.approve), (-1, pp.reject), (0, pp.undecided)):
        freq = np.mean(final == value)
        assert abs(freq - est) <= 4 * np.sqrt(est * (1 - est) / reps) + 1e-9
    assert pp.approve + pp.reject + pp.undecided == pytest.approx(1.0, abs=1e-12)


def test_predictive_already_decided():
    pp = predictive_probability(BayesianRule(), 10, 30)
    assert pp.already_decided and pp.reject == 1.0


def test_smallest_max_rollouts_is_consistent_with_oc():
    rule = BayesianRule()
    n = smallest_max_rollouts(rule, 0.99, 0.8)
    assert operating_characteristics(rule.with_max_rollouts(n), [0.99]).approve[0] >= 0.8
    assert operating_characteristics(rule.with_max_rollouts(n - 1), [0.99]).approve[0] < 0.8
