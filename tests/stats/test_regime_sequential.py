"""The regime rule as a stopping rule, checked against a brute-force walk over every prefix and
by properties: it stops only at a look, at the first look that decides, on the counts of the
rows before it; rows after the stop never change the decision."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clearance.errors import InvalidInputError
from clearance.stats import BayesianRule
from clearance.stats.hierarchical import RegimeRule
from clearance.stats.regime_sequential import REGIME_LOOK_EVERY, regime_campaign_decision, regime_stopping_rule
from clearance.stats.rules import Decision

RULE = RegimeRule(0.9, 0.9, 0.1, min_rollouts=8, max_rollouts=40, look_every=4)


def _brute(rule, regimes, outcomes, count):
    """Every prefix's counts recomputed from scratch; the first n where the rule looks and decides."""
    for n in range(1, len(outcomes) + 1):
        s = [sum(outcomes[i] for i in range(n) if regimes[i] == k) for k in range(count)]
        t = [sum(1 for i in range(n) if regimes[i] == k) for k in range(count)]
        if n >= rule.min_rollouts and (n == rule.max_rollouts or (n - rule.min_rollouts) % rule.look_every == 0):
            decision, _ = rule.decide(s, t)
            if decision is not Decision.CONTINUE:
                return decision, n, tuple(s), tuple(t)
    s = [sum(outcomes[i] for i in range(len(outcomes)) if regimes[i] == k) for k in range(count)]
    t = [regimes.count(k) for k in range(count)]
    return Decision.CONTINUE, None, tuple(s), tuple(t)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 3), st.integers(0, 2**32 - 1), st.integers(1, 40), st.floats(0.6, 1.0))
def test_the_stop_is_the_first_deciding_look_over_the_prefix(count, seed, n, p):
    rng = np.random.default_rng(seed)
    regimes = [int(k) for k in rng.integers(0, count, n)]
    outcomes = [int(u < p) for u in rng.random(n)]
    got = regime_campaign_decision(RULE, regimes, outcomes, count)
    decision, stop, s, t = _brute(RULE, regimes, outcomes, count)
    assert (got.decision, got.stopping_time, got.regime_successes, got.regime_trials) == (decision, stop, s, t)
    assert got.trials == (stop if stop is not None else n)
    assert got.successes == sum(s)
    if stop is not None:
        assert RULE.looks_at(stop)
        # What follows the stop does not move it.
        more = regime_campaign_decision(RULE, regimes[:stop] + [0] * (40 - stop), outcomes[:stop] + [0] * (40 - stop),
                                        count)
        assert (more.decision, more.stopping_time) == (got.decision, got.stopping_time)


def test_an_unfit_regime_stops_a_campaign_the_pooled_rule_would_approve():
    """The issue's case: three regimes at 0.99, one at 0.85 with 20 % of the rows — the pooled
    outcomes approve, the regime rule does not."""
    rng = np.random.default_rng(7)
    regimes = [int(k) for k in rng.choice(4, size=500, p=[0.2, 0.8 / 3, 0.8 / 3, 0.8 / 3])]
    outcomes = [int(rng.random() < (0.85 if k == 0 else 0.99)) for k in regimes]
    pooled = BayesianRule(max_rollouts=500)
    got = regime_campaign_decision(regime_stopping_rule(pooled), regimes, outcomes, 4)
    assert got.decision is not Decision.APPROVE
    from clearance.stats.sequential import campaign_decision

    assert campaign_decision(pooled, outcomes, fixed=False).decision is Decision.APPROVE


def test_the_stopping_rule_is_the_bayes_rules_thresholds_and_horizon():
    rule = BayesianRule(p0=0.9, tau_accept=0.97, tau_reject=0.02, min_rollouts=12, max_rollouts=90)
    got = regime_stopping_rule(rule)
    assert (got.p0, got.tau_accept, got.tau_reject, got.min_rollouts, got.max_rollouts, got.look_every) == \
        (0.9, 0.97, 0.02, 12, 90, REGIME_LOOK_EVERY)


@pytest.mark.parametrize(("call", "message"), [
    (lambda: regime_campaign_decision(RULE, [0, 1], [1], 2), "one regime per outcome"),
    (lambda: regime_campaign_decision(RULE, [0, 2], [1, 1], 2), "regimes in 0…1"),
    (lambda: regime_campaign_decision(RULE, [0] * 41, [1] * 41, 1), "at most N_max"),
])
def test_bad_sequences_are_refused(call, message):
    with pytest.raises(InvalidInputError, match=message):
        call()


def test_only_a_bayes_rule_stops_on_regimes():
    from clearance.stats.rules import ClopperPearsonRule

    with pytest.raises(InvalidInputError, match="a bayes rule"):
        regime_stopping_rule(ClopperPearsonRule())


def test_a_block_goes_to_the_regimes_not_yet_settled_least_fit_first():
    from clearance.stats.regime_sequential import block_after

    rule = RegimeRule(0.9, 0.9, 0.1, min_rollouts=8, max_rollouts=40, look_every=4)
    assert block_after(rule, 3, [], []) == [0, 1, 2, 0, 1, 2, 0, 1]  # in turn until N_min
    regimes = [0, 1, 2] * 12
    outcomes = [1, 1, 0] * 12  # regime 2 fails every time; 0 and 1 never
    n = 28  # a look: 8 + 5 · 4
    post = rule.decide([10, 9, 0], [10, 9, 9])[1]
    block = block_after(rule, 3, regimes[:n], outcomes[:n])
    open_ = sorted((k for k in range(3) if post.fit[k] < rule.tau_accept), key=lambda k: post.fit[k])
    assert block == [open_[j % len(open_)] for j in range(4)] and block[0] == 2
    assert len(block_after(rule, 3, regimes[:36], outcomes[:36])) == 4  # up to N_max = 40
    with pytest.raises(InvalidInputError, match="a look"):
        block_after(rule, 3, regimes[:9], outcomes[:9])  # 9 is not a look


@settings(max_examples=15, deadline=None)
@given(st.integers(2, 4), st.integers(0, 2**32 - 1), st.integers(0, 40))
def test_the_allocation_of_recorded_rows_is_each_block_from_the_rows_before_it(count, seed, n):
    from clearance.stats.regime_sequential import allocated_regimes, block_after

    rng = np.random.default_rng(seed)
    regimes: list[int] = []
    outcomes: list[int] = []
    while len(regimes) < n:
        for k in block_after(RULE, count, regimes, outcomes):
            regimes.append(k)
            outcomes.append(int(rng.random() < 0.9))
    got = allocated_regimes(RULE, count, regimes[:n], outcomes[:n])
    assert got[:n] == regimes[:n]
    # It reaches to the end of the block row n is in (what an interrupted campaign may hold).
    assert len(got) >= n and (len(got) == RULE.max_rollouts or RULE.looks_at(len(got)) or len(got) == RULE.min_rollouts)
