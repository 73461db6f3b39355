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

__all__ = ["ALLOCATIONS", "LEAST_SETTLED", "REGIME_LOOK_EVERY", "RegimeStop", "RegimeWalk", "allocated_regimes",
           "block_after", "block_start", "next_look", "regime_campaign_decision", "regime_stopping_rule"]

#: Rollouts between two looks of a sequential regime campaign (recorded with the campaign's rule).
REGIME_LOOK_EVERY = 10
#: How a campaign that stops on regimes gets its rows: drawn from G (each row's regime is G's),
#: or allocated block by block to the regimes least settled (each row's ζ from its regime's own
#: sub-distribution of G).
BY_G, LEAST_SETTLED = "G", "least-settled"
ALLOCATIONS = (BY_G, LEAST_SETTLED)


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


def regime_bayes_rule(rule: DecisionRule) -> BayesianRule:
    """The rule regimes are judged and stopped by: a bayes rule (its p0, τ_A and τ_R decide on them)."""
    if not isinstance(rule, BayesianRule):
        raise InvalidInputError(expected("--regimes with a bayes rule (its τ_A and τ_R decide on the regimes)",
                                         f"a {getattr(rule, 'name', type(rule).__name__)} rule"))
    return rule


def regime_stopping_rule(rule: DecisionRule, look_every: int = REGIME_LOOK_EVERY) -> RegimeRule:
    """The regime rule a campaign under the bayes rule ``rule`` stops by: its p0, τ_A, τ_R, N_min
    and N_max, looking every ``look_every`` rollouts."""
    rule = regime_bayes_rule(rule)
    return RegimeRule(rule.p0, rule.tau_accept, rule.tau_reject, min_rollouts=rule.min_rollouts,
                      max_rollouts=rule.max_rollouts, look_every=look_every)


class RegimeWalk:
    """Outcomes entering a regime campaign in index order: the counts per regime, and the regime
    rule's decision at each look (the one walk of the stopping rule, for the campaign as the rows
    arrive and for :func:`regime_campaign_decision` over recorded rows)."""

    def __init__(self, rule: RegimeRule, count: int) -> None:
        self.rule, self.count = rule, count
        self.successes, self.trials = [0] * count, [0] * count
        self.n = 0

    def add(self, regime: int, safe: bool) -> Decision:
        """Rollout ``n`` in ``regime``; the rule's decision if this is a look that decides, else continue."""
        if isinstance(regime, bool) or not (isinstance(regime, int) and 0 <= regime < self.count):
            raise InvalidInputError(expected(f"regimes in 0…{self.count - 1}", f"rollout {self.n} in {regime!r}"))
        self.trials[regime] += 1
        self.successes[regime] += int(bool(safe))
        self.n += 1
        if not self.rule.looks_at(self.n):
            return Decision.CONTINUE
        return self.rule.decide(self.successes, self.trials)[0]

    def stop(self, decision: Decision) -> RegimeStop:
        return RegimeStop(decision, self.n, None if decision is Decision.CONTINUE else self.n, tuple(self.successes),
                          tuple(self.trials))


def regime_campaign_decision(rule: RegimeRule, regimes: Sequence[int], outcomes: Sequence[int],
                             count: int) -> RegimeStop:
    """The decision of a sequential campaign over ``outcomes`` (1 safe) in index order, rollout i
    in regime ``regimes[i]`` of ``count``: stopped at the first look that decides."""
    if len(regimes) != len(outcomes) or len(outcomes) > rule.max_rollouts:
        raise InvalidInputError(expected(f"one regime per outcome, at most N_max = {rule.max_rollouts} outcomes",
                                         (len(regimes), len(outcomes))))
    walk = RegimeWalk(rule, count)
    for k, y in zip(regimes, outcomes):
        decision = walk.add(k, bool(y))
        if decision is not Decision.CONTINUE:
            return walk.stop(decision)
    return walk.stop(Decision.CONTINUE)


def block_start(rule: RegimeRule, n: int) -> int:
    """The first row of the block that row ``n`` is in: 0 before N_min, else the last look ≤ n."""
    return 0 if n < rule.min_rollouts else rule.min_rollouts + (n - rule.min_rollouts) // rule.look_every * rule.look_every


def next_look(rule: RegimeRule, n: int) -> int:
    """The first look after ``n`` rollouts (N_max at most): the earliest the rule can stop."""
    look = rule.min_rollouts if n < rule.min_rollouts else block_start(rule, n) + rule.look_every
    return min(look, rule.max_rollouts)


def block_after(rule: RegimeRule, count: int, regimes: Sequence[int], outcomes: Sequence[int]) -> list[int]:
    """The regimes of the next block of rows of a campaign allocating to the least settled regimes,
    given its rows so far (``len(outcomes)`` is 0 or a look of ``rule``).

    Before N_min the regimes take turns (row i in regime i mod K). After a look, the next
    ``look_every`` rows (up to N_max) go to the regimes not yet settled fit (P(p_k ≥ p0) < τ_A),
    least fit first, in turn; when every regime is settled fit, to all of them, least fit first.
    A deterministic function of the rows before the block, so an audit re-derives it."""
    n = len(outcomes)
    if n == 0:
        return [i % count for i in range(min(rule.min_rollouts, rule.max_rollouts))]
    if not rule.looks_at(n) or n >= rule.max_rollouts:
        raise InvalidInputError(expected(f"a block to start at a look before N_max = {rule.max_rollouts}", n))
    s, t = [0] * count, [0] * count
    for k, y in zip(regimes, outcomes):
        t[k] += 1
        s[k] += int(bool(y))
    _, post = rule.decide(s, t)
    order = sorted(range(count), key=lambda k: (post.fit[k], k))
    open_ = [k for k in order if post.fit[k] < rule.tau_accept] or order
    return [open_[j % len(open_)] for j in range(min(rule.look_every, rule.max_rollouts - n))]


def allocated_regimes(rule: RegimeRule, count: int, regimes: Sequence[int], outcomes: Sequence[int]) -> list[int]:
    """The regime each row should have been allocated (``block_after``, block by block from the
    rows before each), given the contiguous rows 0 … n − 1: the rows' own and those of the block that
    starts at or before row n (what an interrupted campaign may hold past its prefix). What an
    audit or a resume compares with the recorded regimes."""
    out: list[int] = []
    while len(out) <= len(outcomes) and len(out) < rule.max_rollouts:  # every block whose rows before are in
        n = len(out)
        out += block_after(rule, count, regimes[:n], outcomes[:n])
    return out
