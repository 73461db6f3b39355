"""The optimal boundary test: its table checked by an independent programme, its lower bound
by a linear programme over randomized tests, the budget's limit by Neyman–Pearson."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize
from scipy import stats as sps

from clearance.errors import InvalidInputError
from clearance.stats import (
    BoundaryRule,
    DesignRequirements,
    SPRTRule,
    design_rule,
    fixed_n_test,
    monte_carlo_operating_characteristics,
    operating_characteristics,
    optimal_test,
    rule_from_description,
    separation,
)


def table_oc(approve_max, reject_min, p):
    """P(approve | p) and E[N | p] of a written table, by a dictionary programme over (n, F)
    that reads only the two lists (no rule object, no thresholds, no bands)."""
    alive = {0: 1.0}
    approve = expected_n = 0.0
    for n in range(1, len(approve_max) + 1):
        nxt: dict[int, float] = {}
        for f, mass in alive.items():
            expected_n += mass  # one more rollout for every campaign still running
            nxt[f] = nxt.get(f, 0.0) + mass * p
            nxt[f + 1] = nxt.get(f + 1, 0.0) + mass * (1 - p)
        alive = {}
        for f, mass in nxt.items():
            if f <= approve_max[n - 1]:
                approve += mass
            elif f < reject_min[n - 1]:
                alive[f] = mass
    return approve, expected_n


@pytest.fixture(scope="module")
def default_optimal():
    return optimal_test(p0=0.95, alpha=0.05, p1=0.99, power=0.8, max_rollouts=171)


def test_default_optimal_meets_the_issue_by_an_independent_programme(default_optimal):
    d = default_optimal
    rule = d.rule
    far, en0 = table_oc(rule.approve_max_failures, rule.reject_min_failures, 0.95)
    power, en1 = table_oc(rule.approve_max_failures, rule.reject_min_failures, 0.99)
    assert d.feasible and far <= 0.05 and power >= 0.8
    assert en1 <= 78.94 and en0 <= 36.0
    assert (far, power, en0, en1) == pytest.approx(
        (d.false_approval_rate, d.power, d.expected_rollouts_p0, d.expected_rollouts_p1), abs=1e-10)
    # The randomized optimum, and the returned test's place above it.
    assert 78.0 < d.lower_bound <= en1 <= d.lower_bound * 1.01
    assert d.gap == pytest.approx(en1 / d.lower_bound - 1)
    # False approval on all of [0.90, 0.95], not only at p0 (monotone in p).
    for p in np.linspace(0.90, 0.95, 11):
        assert table_oc(rule.approve_max_failures, rule.reject_min_failures, p)[0] <= 0.05 + 1e-15


def test_optimal_beats_every_other_family_and_never_beats_its_bound(default_optimal):
    d = default_optimal
    bayes = design_rule(DesignRequirements(max_budget=171)).design
    fixed = fixed_n_test(0.95, 0.05, 0.99, 0.8)
    assert d.lower_bound <= d.expected_rollouts_p1 < bayes.expected_rollouts_p1 < fixed.rollouts
    assert d.expected_rollouts_p0 < bayes.expected_rollouts_p0 - 15  # the reject side is where it gains


def test_minimize_p0_and_both():
    p0 = optimal_test(max_rollouts=171, minimize="p0")
    both = optimal_test(max_rollouts=171, minimize="both")
    p1 = optimal_test(max_rollouts=171, minimize="p1")
    assert p0.feasible and both.feasible
    assert p0.lower_bound <= p0.expected_rollouts_p0 <= p1.expected_rollouts_p0
    assert both.lower_bound <= both.objective <= 0.5 * (p1.expected_rollouts_p0 + p1.expected_rollouts_p1) + 1e-9
    assert 34.0 < p0.lower_bound < p0.expected_rollouts_p0 < 34.6


def test_high_reliability_target():
    d = optimal_test(p0=0.99, alpha=0.05, p1=0.999, power=0.8, max_rollouts=1000)
    assert d.feasible
    far, en0 = table_oc(d.rule.approve_max_failures, d.rule.reject_min_failures, 0.99)
    power, en1 = table_oc(d.rule.approve_max_failures, d.rule.reject_min_failures, 0.999)
    assert far <= 0.05 and power >= 0.8
    assert en1 <= 1.01 * d.lower_bound and en1 < 300 and en0 < 110
    assert fixed_n_test(0.99, 0.05, 0.999, 0.8).rollouts == 473


def lp_lower_bound(p0, p1, alpha, power, horizon):
    """The best randomized test as a linear programme over occupation measures.

    z_c, z_a, z_r(n, F) ≥ 0 are the path-normalised masses that continue, approve or reject at
    (n, F): P_p(act a at (n, F)) = z_a(n, F) p^(n−F) (1 − p)^F, whatever p. The inflow of a
    state is what continued from its two parents; nothing continues at the horizon."""
    states = [(n, f) for n in range(horizon + 1) for f in range(n + 1)]
    index = {s: i for i, s in enumerate(states)}
    k = len(states)
    w = lambda p, n, f: p ** (n - f) * (1 - p) ** f  # noqa: E731
    cost = np.zeros(3 * k)
    a_ub, b_ub, a_eq, b_eq = [], [], [], []
    far, pw = np.zeros(3 * k), np.zeros(3 * k)
    for (n, f), i in index.items():
        cost[i] = w(p1, n, f)  # continuing costs one rollout under p1
        far[k + i], pw[k + i] = w(p0, n, f), w(p1, n, f)
        row = np.zeros(3 * k)
        row[[i, k + i, 2 * k + i]] = 1.0
        for parent in ((n - 1, f), (n - 1, f - 1)):
            if parent in index:
                row[index[parent]] -= 1.0
        a_eq.append(row)
        b_eq.append(1.0 if n == 0 else 0.0)
    a_ub += [far, -pw]
    b_ub += [alpha, -power]
    bounds = [(0, 0) if i < k and states[i][0] == horizon else (0, None) for i in range(3 * k)]
    res = optimize.linprog(cost, A_ub=np.array(a_ub), b_ub=b_ub, A_eq=np.array(a_eq), b_eq=b_eq, bounds=bounds,
                           method="highs")
    assert res.status == 0
    return res.fun


@pytest.mark.parametrize("p0,p1,alpha,power,horizon", [(0.7, 0.9, 0.05, 0.6, 20), (0.8, 0.95, 0.1, 0.7, 25),
                                                       (0.9, 0.99, 0.2, 0.5, 12)])
def test_lower_bound_is_the_randomized_optimum_by_a_linear_programme(p0, p1, alpha, power, horizon):
    d = optimal_test(p0=p0, alpha=alpha, p1=p1, power=power, max_rollouts=horizon)
    assert d.lower_bound == pytest.approx(lp_lower_bound(p0, p1, alpha, power, horizon), rel=1e-7, abs=1e-9)
    if d.feasible:
        assert d.expected_rollouts_p1 >= d.lower_bound - 1e-9


@settings(max_examples=25, deadline=None)
@given(p0=st.floats(0.6, 0.97), gap=st.floats(0.02, 0.3), alpha=st.floats(0.02, 0.2), power=st.floats(0.5, 0.9),
       horizon=st.integers(20, 120), minimize=st.sampled_from(["p1", "p0", "both"]))
def test_any_returned_table_keeps_alpha_and_its_numbers(p0, gap, alpha, power, horizon, minimize):
    p1 = min(p0 + gap * (1 - p0) * 3, 0.999)
    d = optimal_test(p0=p0, alpha=alpha, p1=p1, power=power, max_rollouts=horizon, minimize=minimize)
    far, en0 = table_oc(d.rule.approve_max_failures, d.rule.reject_min_failures, p0)
    pw, en1 = table_oc(d.rule.approve_max_failures, d.rule.reject_min_failures, p1)
    assert (far, pw, en0, en1) == pytest.approx(
        (d.false_approval_rate, d.power, d.expected_rollouts_p0, d.expected_rollouts_p1), abs=1e-9)
    limit = separation(p0, alpha, power, horizon)
    if d.feasible:
        assert far <= alpha and pw >= power and d.objective >= d.lower_bound - 1e-9
        assert limit.p1_any_test is not None and limit.p1_any_test <= p1 + 1e-12
    elif limit.p1_fixed_n is not None and limit.p1_fixed_n <= p1:
        pytest.fail("the fixed-N test meets the requirements, the optimal search said infeasible")


def test_optimal_table_by_seeded_monte_carlo(default_optimal):
    oc = monte_carlo_operating_characteristics(default_optimal.rule, [0.95, 0.99], 40_000,
                                               np.random.default_rng(2026), evaluate_rule=True)
    exact = operating_characteristics(default_optimal.rule, [0.95, 0.99])
    se = np.sqrt(exact.approve * (1 - exact.approve) / 40_000)
    assert np.all(np.abs(oc.approve - exact.approve) < 5 * se)
    assert np.all(np.abs(oc.expected_rollouts - exact.expected_rollouts) < 1.0)


def test_truncated_sprt_breaks_alpha_where_the_optimal_test_keeps_it():
    sprt = SPRTRule(p0=0.95, p1=0.99, alpha=0.05, beta=0.2, max_rollouts=250)
    assert operating_characteristics(sprt, [0.95]).approve[0] > 0.05
    assert optimal_test(max_rollouts=250).false_approval_rate <= 0.05


def test_boundary_rule_decides_from_its_table_and_reports_q():
    rule = BoundaryRule(0.95, approve_max_failures=[-1, -1, 0, 0], reject_min_failures=[2, 1, 1, 1],
                        alpha=0.05, p1=0.99, power=0.8)
    assert rule.min_rollouts == 2 and rule.max_rollouts == 4
    assert [rule.decide(s, 3).value for s in (3, 2)] == ["approve", "reject"]
    assert rule.decide(2, 2).value == "continue" and rule.decide(1, 2).value == "reject"
    assert rule.statistic(3, 3) == pytest.approx(1 - 0.95 ** 4)  # q_n under the uniform prior
    assert rule_from_description(rule.describe()) == rule and hash(rule_from_description(rule.describe())) == hash(rule)
    th = rule.thresholds()
    assert th.approve_min.tolist() == [1, 2, 3, 3, 4] and th.reject_max.tolist() == [-1, -1, 1, 2, 3]


@pytest.mark.parametrize("kwargs,message", [
    (dict(approve_max_failures=[0, 0], reject_min_failures=[1]), "reject_min_failures of length 2"),
    (dict(approve_max_failures=[1], reject_min_failures=[1]), "a(n) < r(n)"),
    (dict(approve_max_failures=[2], reject_min_failures=[3]), "approve_max_failures in −1 … n"),
    (dict(approve_max_failures=[-2], reject_min_failures=[1]), "integer ≥ -1"),
    (dict(approve_max_failures=[0], reject_min_failures=[5]), "reject_min_failures in 0 … n + 1"),
    (dict(approve_max_failures="0", reject_min_failures=[1]), "non-empty list"),
    (dict(approve_max_failures=[0.5], reject_min_failures=[1]), "integer"),
    (dict(approve_max_failures=[0], reject_min_failures=[1], max_rollouts=3), "max_rollouts = 1"),
])
def test_boundary_rule_refuses_malformed_tables(kwargs, message):
    with pytest.raises(InvalidInputError, match=re.escape(message)):
        BoundaryRule(0.95, **kwargs)


@pytest.mark.parametrize("kwargs,message", [
    (dict(p1=0.9), "p1 > p0"), (dict(minimize="p2"), "minimize among"), (dict(max_rollouts=0), "≥ 1"),
    (dict(max_rollouts=6000), "≤ 5000"), (dict(alpha=1.5), r"alpha in \(0, 1\)")])
def test_optimal_test_refuses_bad_requirements(kwargs, message):
    with pytest.raises(InvalidInputError, match=message):
        optimal_test(**kwargs)


def test_infeasible_budget_says_so_and_keeps_alpha():
    d = optimal_test(max_rollouts=40)
    assert not d.feasible and d.false_approval_rate <= 0.05 and d.power < 0.8
    assert d.lower_bound == float("inf")  # no randomized test reaches the power either (Neyman–Pearson)


@pytest.mark.parametrize("p0,alpha,power,n", [(0.95, 0.05, 0.8, 171), (0.99, 0.05, 0.8, 2000), (0.9, 0.1, 0.9, 60)])
def test_separation_by_bisection_and_closed_form(p0, alpha, power, n):
    s = separation(p0, alpha, power, n)
    k = s.max_failures
    assert sps.binom.cdf(k, n, 1 - p0) <= alpha < sps.binom.cdf(k + 1, n, 1 - p0)
    # The fixed-N test reaches the power exactly at its p1 (closed form vs the binomial cdf).
    assert sps.binom.cdf(k, n, 1 - s.p1_fixed_n) == pytest.approx(power, abs=1e-9)
    # The randomized Neyman–Pearson test (size exactly α) reaches it at the any-test limit.
    gamma = (alpha - sps.binom.cdf(k, n, 1 - p0)) / sps.binom.pmf(k + 1, n, 1 - p0)
    q = s.p1_any_test
    assert sps.binom.cdf(k, n, 1 - q) + gamma * sps.binom.pmf(k + 1, n, 1 - q) == pytest.approx(power, abs=1e-9)
    assert p0 < s.p1_any_test <= s.p1_fixed_n < 1
    # No test with this budget does better: the optimal search at a p1 below the limit is infeasible.
    if n <= 200:
        below = optimal_test(p0=p0, alpha=alpha, p1=(p0 + s.p1_any_test) / 2 + (s.p1_any_test - p0) * 0.45,
                             power=power, max_rollouts=n)
        assert not below.feasible


def test_separation_when_the_budget_cannot_approve_at_all():
    s = separation(0.999, 0.05, 0.8, 2000)  # "can I show 0.999 with 2,000 rollouts?": no
    assert s.p1_any_test is None and s.p1_fixed_n is None and s.max_failures == -1
    assert s.rollouts_to_approve == 2995 and 0.999 ** 2995 <= 0.05 < 0.999 ** 2994
