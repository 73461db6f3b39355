"""Calibrated designs: the search, the fixed-N reference, τ_A calibration, exact success runs,
and probability_best where a posterior's density is unbounded."""

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from clearance.errors import InvalidInputError
from clearance.stats import (
    BayesianRule,
    DesignRequirements,
    calibrate_tau_accept,
    design_rule,
    false_approval_rate,
    fixed_n_test,
    probability_best,
    success_run_length,
)


def reference_oc(rule, p):
    """An independent DP: the distribution of S over the whole lattice, calling the rule's own
    ``decide`` on every cell (no thresholds, no bands, no shared code with ``propagate``)."""
    alive = {0: 1.0}
    approve = 0.0
    stopped_n = 0.0
    for n in range(1, rule.max_rollouts + 1):
        nxt = {}
        for s, mass in alive.items():
            nxt[s] = nxt.get(s, 0.0) + mass * (1 - p)
            nxt[s + 1] = nxt.get(s + 1, 0.0) + mass * p
        alive = {}
        for s, mass in nxt.items():
            d = rule.decide(s, n).value
            if d == "approve":
                approve += mass
                stopped_n += n * mass
            elif d == "reject":
                stopped_n += n * mass
            else:
                alive[s] = mass
    rest = sum(alive.values())
    return approve, stopped_n + rule.max_rollouts * rest


@pytest.fixture(scope="module")
def default_design():
    return design_rule(DesignRequirements(p0=0.95, alpha=0.05, p1=0.99, power=0.8))


def test_default_design_meets_the_guarantee_by_an_independent_dp(default_design):
    d = default_design
    assert d.feasible
    far, en0 = reference_oc(d.design.rule, 0.95)
    power, en1 = reference_oc(d.design.rule, 0.99)
    assert far <= 0.05 and power >= 0.8
    assert far == pytest.approx(d.design.false_approval_rate, abs=1e-12)
    assert power == pytest.approx(d.design.power, abs=1e-12)
    assert (en0, en1) == pytest.approx((d.design.expected_rollouts_p0, d.design.expected_rollouts_p1), abs=1e-9)
    # The bar: at most 0.75 × the best fixed-N test's 124 rollouts, at p1.
    assert en1 <= 0.75 * 124


def test_sup_below_p0_is_at_p0(default_design):
    rule = default_design.design.rule
    below = [reference_oc(rule, p)[0] for p in (0.90, 0.93, 0.945, 0.9499)]
    assert all(x <= default_design.design.false_approval_rate for x in below)


def test_fixed_n_reference_matches_brute_force():
    t = fixed_n_test(0.95, 0.05, 0.99, 0.8)
    assert (t.rollouts, t.max_failures) == (124, 2)
    assert t.false_approval_rate == pytest.approx(0.0495, abs=5e-5) and t.power == pytest.approx(0.872, abs=5e-4)
    for n in range(1, 124):  # nothing smaller works, whatever k
        ok = [k for k in range(n + 1) if sps.binom.cdf(k, n, 0.05) <= 0.05]
        assert not ok or sps.binom.cdf(max(ok), n, 0.01) < 0.8


def test_infeasible_budget_says_so_and_keeps_the_guarantee_if_it_can():
    r = design_rule(DesignRequirements(max_budget=50))
    assert not r.feasible
    assert r.design.false_approval_rate <= 0.05 and r.design.power < 0.8
    assert r.fixed_n is None


@pytest.mark.parametrize("objective", ["en-p0", "max-n"])
def test_other_objectives_meet_the_requirements(objective):
    r = design_rule(DesignRequirements(objective=objective, max_budget=300))
    assert r.feasible and r.design.meets(r.requirements)
    if objective == "max-n":
        assert r.design.rule.max_rollouts <= 124  # the fixed-N test is in the family's reach



@pytest.mark.parametrize("req", [
    DesignRequirements(max_budget=200),
    DesignRequirements(objective="en-mean", p0=0.8, p1=0.9, max_budget=100),
    DesignRequirements(objective="max-n", p0=0.9, alpha=0.1, p1=0.97, power=0.9, max_budget=100, search_prior=True),
    DesignRequirements(max_budget=60),  # infeasible: the closest design, which the bound never touches
], ids=["en-p1", "en-mean", "max-n-priors", "infeasible"])
def test_the_bound_changes_no_design(req, monkeypatch):
    """The branch and bound leaves out rules that cannot win; without it (the plain programme
    over every rule and every truncation), the same design, with the same numbers to the bit."""
    from clearance.stats import design as module

    looks = []
    real_may_improve = module._Best.may_improve

    def counted(self, *args):
        keep = real_may_improve(self, *args)
        looks.append(int((~keep).sum()))
        return keep

    module._design_rule.cache_clear()
    monkeypatch.setattr(module._Best, "may_improve", counted)
    bounded = module.design_rule(req)
    monkeypatch.setattr(module, "_bounded_programme",
                        lambda am, rm, p, start, best: module.propagate(am, rm, p, start)[:2])
    module._design_rule.cache_clear()
    plain = module.design_rule(req)
    module._design_rule.cache_clear()
    assert bounded.design == plain.design and bounded.feasible == plain.feasible
    assert (bounded.candidates, bounded.lattices) == (plain.candidates, plain.lattices)
    assert (sum(looks) > 0) == bounded.feasible  # it prunes once a design is held, and only then

def test_requirements_are_checked():
    with pytest.raises(InvalidInputError, match="expected p1 > p0"):
        DesignRequirements(p1=0.9)
    with pytest.raises(InvalidInputError, match="expected an objective"):
        DesignRequirements(objective="fast")
    with pytest.raises(InvalidInputError, match="expected a max budget"):
        DesignRequirements(max_budget=10**6)


@settings(max_examples=15, deadline=None)
@given(st.floats(0.85, 0.98), st.sampled_from([0.01, 0.05, 0.1]), st.integers(20, 120))
def test_calibrated_tau_is_the_smallest_that_meets_alpha(p0, alpha, n_max):
    rule = BayesianRule(p0=p0, tau_accept=0.6, tau_reject=0.05, min_rollouts=min(10, n_max), max_rollouts=n_max)
    try:
        cal = calibrate_tau_accept(rule, alpha)
    except InvalidInputError:
        return  # no τ_A can approve within the horizon at this α
    assert false_approval_rate(cal) <= alpha
    # Every τ_A in (previous attainable q, calibrated] draws the same lattice; the previous
    # attainable q value itself must break the guarantee.
    qs = {rule.statistic(s, n) for n in range(rule.min_rollouts, n_max + 1) for s in range(n + 1)}
    lower = [q for q in qs if rule.tau_reject < q < cal.tau_accept]
    if lower:
        previous = BayesianRule(p0, max(lower), 0.05, rule.prior, rule.min_rollouts, n_max)
        assert false_approval_rate(previous) > alpha


def _exact_run_length(r: float, c: float) -> int:
    rr, miss = Fraction(r), 1 - Fraction(c)
    n = 1
    while rr ** n > miss:
        n += 1
    return n


@settings(max_examples=60, deadline=None)
@given(st.floats(0.5, 0.99), st.floats(0.5, 0.99))
def test_success_run_length_is_exact(r, c):
    assert success_run_length(r, c) == _exact_run_length(r, c)


@pytest.mark.parametrize(("r", "c"), [(0.5, 0.75), (0.5, 0.875), (0.9, 0.19), (0.8, 0.36), (0.95, 0.95)])
def test_success_run_length_on_exact_cases(r, c):
    assert success_run_length(r, c) == _exact_run_length(r, c)


def test_probability_best_with_an_unbounded_density_matches_mpmath():
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 30
    a, b = np.array([91.5, 10.5]), np.array([9.5, 0.5])
    got = probability_best(a, b)

    def second_beats_first(p):  # compare against mpmath: ∫ f_2 F_1 dp at 30 digits
        return mp.betainc(a[0], b[0], 0, p, regularized=True) * p ** (a[1] - 1) * (1 - p) ** (b[1] - 1) / mp.beta(a[1], b[1])

    ref = float(mp.quad(second_beats_first, [0, 0.5, 0.8, 0.9, 0.95, 0.99, 0.999, 1]))
    assert abs(got[1] - ref) <= 1e-9 and abs(got[0] - (1 - ref)) <= 1e-9
    assert ref == pytest.approx(0.8302065498, abs=1e-10)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.tuples(st.floats(0.5, 200), st.floats(0.5, 50)), min_size=2, max_size=5))
def test_probability_best_sums_to_one(params):
    a, b = (np.array(x) for x in zip(*params))
    assert probability_best(a, b).sum() == pytest.approx(1.0, abs=1e-8)
