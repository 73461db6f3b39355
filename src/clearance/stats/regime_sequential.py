"""The regime rule as a stopping rule: a sequential campaign that stops when every regime is
settled fit, or one is settled unfit (``hierarchical.RegimeRule``, beyond the paper's pooled
eq:stopping_time).

Outcomes enter in index order, each with its regime; the rule looks at N_min and every
``look_every`` rollouts after it (a look computes the hierarchical posterior on its grid, ~25 ms),
and at N_max. The first look whose decision is not ``continue`` is the stopping time; rollouts
after it are kept and never change the decision, as for the pooled rule.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from clearance.errors import InvalidInputError, expected
from clearance.stats.hierarchical import RegimeRule
from clearance.stats.rules import BayesianRule, Decision, DecisionRule

__all__ = ["REGIME_LOOK_EVERY", "RegimeStop", "regime_campaign_decision", "regime_stopping_rule"]

#: Rollouts between two looks of a sequential regime campaign (recorded with the campaign's rule).
REGIME_LOOK_EVERY = 10


@dataclass(frozen=True)
class RegimeStop:
    """Where a sequence of (regime, outcome) pairs stops under a regime rule."""

    decision: Decision
    #: The rollouts used: the stopping time, or every outcome given when none stopped.
    trials: int
    stopping_time: int | None
    #: Per regime, over the rollouts used.
    regime_successes: tuple[int, ...]
    regime_trials: tuple[int, ...]

    @property
    def successes(self) -> int:
        return sum(self.regime_successes)


def regime_stopping_rule(rule: DecisionRule, look_every: int = REGIME_LOOK_EVERY) -> RegimeRule:
    """The regime rule a campaign under the bayes rule ``rule`` stops by: its p0, τ_A, τ_R, N_min
    and N_max, looking every ``look_every`` rollouts."""
    if not isinstance(rule, BayesianRule):
        raise InvalidInputError(expected("a bayes rule to stop on the regimes (its τ_A and τ_R decide)",
                                         f"a {getattr(rule, 'name', type(rule).__name__)} rule"))
    return RegimeRule(rule.p0, rule.tau_accept, rule.tau_reject, min_rollouts=rule.min_rollouts,
                      max_rollouts=rule.max_rollouts, look_every=look_every)


def regime_campaign_decision(rule: RegimeRule, regimes: Sequence[int], outcomes: Sequence[int],
                             count: int) -> RegimeStop:
    """The decision of a sequential campaign over ``outcomes`` (1 safe) in index order, rollout i
    in regime ``regimes[i]`` of ``count``: stopped at the first look that decides."""
    if len(regimes) != len(outcomes) or len(outcomes) > rule.max_rollouts:
        raise InvalidInputError(expected(f"one regime per outcome, at most N_max = {rule.max_rollouts} outcomes",
                                         (len(regimes), len(outcomes))))
    s, n = [0] * count, [0] * count
    for i, (k, y) in enumerate(zip(regimes, outcomes)):
        if isinstance(k, bool) or not (isinstance(k, int) and 0 <= k < count):
            raise InvalidInputError(expected(f"regimes in 0…{count - 1}", f"rollout {i} in {k!r}"))
        n[k] += 1
        s[k] += int(bool(y))
        if rule.looks_at(i + 1):
            decision, _ = rule.decide(s, n)
            if decision is not Decision.CONTINUE:
                return RegimeStop(decision, i + 1, i + 1, tuple(s), tuple(n))
    return RegimeStop(Decision.CONTINUE, len(outcomes), None, tuple(s), tuple(n))
