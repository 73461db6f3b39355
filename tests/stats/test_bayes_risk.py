"""The Bayes-risk rule: backward induction equals brute force over every rule at small N, its
expected loss is the least of every family at its costs (exact), and the forward evaluation of
expected loss agrees with seeded Monte Carlo of the prior."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

from clearance.errors import InvalidInputError
from clearance.stats import BayesianRule, BetaPrior, optimal_test
from clearance.stats.bayes_risk import Costs, bayes_risk_rule, expected_loss


def _policy_loss(policy: dict, costs: Costs, big_n: int) -> float:
    """Expected loss of a table of actions per state (n, S), by recursion over the predictive —
    written independently of the boundary-table code."""
    a0, b0 = costs.prior.alpha, costs.prior.beta

    def stop(n, s, act):
        p_low = special.betainc(a0 + s, b0 + n - s, costs.p0)
        return costs.false_approval * p_low if act == "A" else costs.false_rejection * (1 - p_low)

    def value(n, s):
        act = policy[(n, s)] if n > 0 else "C"
        if act != "C":
            return stop(n, s, act)
        pred = (a0 + s) / (a0 + b0 + n)
        return costs.per_rollout + pred * value(n + 1, s + 1) + (1 - pred) * value(n + 1, s)

    return value(0, 0)


@pytest.mark.parametrize("costs", [Costs(0.01, 1.0, 0.3), Costs(0.001, 1.0, 1.0, p0=0.8),
                                   Costs(0.05, 2.0, 0.5, p0=0.7, prior=BetaPrior(2, 1)), Costs(0.0, 1.0, 0.1)])
def test_backward_induction_equals_brute_force_over_every_rule(costs):
    big_n = 3
    states = [(n, s) for n in range(1, big_n + 1) for s in range(n + 1)]
    choices = [("A", "R", "C") if n < big_n else ("A", "R") for n, _ in states]
    best = min(_policy_loss(dict(zip(states, acts)), costs, big_n) for acts in itertools.product(*choices))
    design = bayes_risk_rule(costs, big_n)
    assert design.expected_loss == pytest.approx(best, rel=1e-12, abs=1e-15)
    assert expected_loss(design.rule, costs) == pytest.approx(best, rel=1e-12, abs=1e-15)


def test_its_expected_loss_is_the_least_of_every_family_at_its_costs():
    costs = Costs(per_rollout=0.0005, false_approval=1.0, false_rejection=0.2, p0=0.95)
    design = bayes_risk_rule(costs, 171)
    mine = expected_loss(design.rule, costs)
    assert mine == pytest.approx(design.expected_loss, rel=1e-10)
    others = {"paper": expected_loss(BayesianRule(), costs),
              "paper fixed": expected_loss(BayesianRule(), costs, fixed=True),
              "optimal test": expected_loss(optimal_test(max_rollouts=171).rule, costs),
              "strict bayes": expected_loss(BayesianRule(tau_accept=0.99, max_rollouts=171), costs)}
    assert all(mine <= v + 1e-12 for v in others.values()), (mine, others)
    assert mine < min(design.loss_without_rollouts)


def test_expected_loss_equals_seeded_monte_carlo_of_the_prior():
    costs = Costs(0.002, 1.0, 0.4, p0=0.9)
    rule = BayesianRule(p0=0.9, min_rollouts=10, max_rollouts=40)
    rng = np.random.default_rng(np.random.SeedSequence(3))
    losses = []
    for p in rng.beta(1, 1, 8_000):
        s, n, decision = 0, 0, "continue"
        while n < rule.max_rollouts:
            n += 1
            s += rng.random() < p
            decision = rule.decide(s, n).value
            if decision != "continue":
                break
        wrong = (costs.false_approval if decision == "approve" and p < 0.9 else
                 costs.false_rejection if decision != "approve" and p >= 0.9 else 0.0)
        losses.append(costs.per_rollout * n + wrong)
    losses = np.array(losses)
    assert abs(expected_loss(rule, costs) - losses.mean()) < 4 * losses.std() / np.sqrt(len(losses))


@settings(max_examples=30, deadline=None)
@given(c=st.floats(0, 0.05), la=st.floats(0.1, 10), lr=st.floats(0.1, 10), p0=st.floats(0.5, 0.99),
       n=st.integers(1, 60))
def test_more_rollouts_allowed_never_cost_more(c, la, lr, p0, n):
    costs = Costs(c, la, lr, p0=p0)
    short, longer = bayes_risk_rule(costs, n), bayes_risk_rule(costs, n + 5)
    assert longer.expected_loss <= short.expected_loss + 1e-12
    # Dearer false approvals never approve more.
    dear = bayes_risk_rule(Costs(c, 2 * la, lr, p0=p0), n).rule
    assert all(a2 <= a1 for a1, a2 in zip(short.rule.approve_max_failures, dear.approve_max_failures))


def test_bad_costs_are_refused():
    with pytest.raises(InvalidInputError, match="cost per rollout"):
        Costs(-1.0, 1.0, 1.0)
    with pytest.raises(InvalidInputError, match="false approval"):
        Costs(0.1, 0.0, 1.0)
