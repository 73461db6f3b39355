"""Running a decision rule over an ordered stream of outcomes (sec:sequential).

Outcomes enter in index order; the stopping time N_π (eq:stopping_time) is the first n
at which the rule approves or rejects, or N_max if it never does. Outcomes past the
stopping time are counted but never change the decision.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats.rules import CONTINUE_CODE, Decision, DecisionRule


@dataclass(frozen=True)
class SequentialStep:
    """State of the evidence after rollout n."""

    n: int
    successes: int
    statistic: float
    decision: Decision


@dataclass(frozen=True)
class SequentialResult:
    """The decision a rule reached on an ordered stream of outcomes.

    ``stopping_time`` is N_π: the n of the approve / reject decision, N_max when the rule
    ran to its horizon undecided, ``None`` when the outcomes ran out first.
    """

    decision: Decision
    stopping_time: int | None
    successes: int
    failures: int
    trajectory: list[SequentialStep] = field(repr=False)
    outcomes_ignored: int = 0

    @property
    def trials(self) -> int:
        return self.successes + self.failures

    @property
    def reached_horizon(self) -> bool:
        return self.stopping_time is not None


def as_outcomes(outcomes: Iterable[object]) -> np.ndarray:
    """Check and convert outcomes (bools or 0/1 integers) to a 0/1 int8 array."""
    values = list(outcomes)
    for i, y in enumerate(values):
        if isinstance(y, (bool, np.bool_)):
            continue
        if y not in (0, 1):
            raise InvalidInputError(expected(f"outcome {i + 1} to be 0 or 1", y))
    return np.asarray([int(bool(y)) for y in values], dtype=np.int8)


def stops(rule: DecisionRule, decision: Decision, n: int) -> bool:
    """Whether the rule stops after n outcomes (eq:stopping_time): it decided, or n reached N_max.

    The one definition of the stopping time: :func:`run_sequential` applies it to a whole
    stream at once (vectorized), a campaign (``campaign._OrderedEvidence``) outcome by outcome.
    """
    return decision is not Decision.CONTINUE or n >= rule.max_rollouts


def run_sequential(rule: DecisionRule, outcomes: Iterable[object]) -> SequentialResult:
    """Feed outcomes Y_1, Y_2, … to ``rule`` in order until it stops (eq:stopping_time).

    Args:
        rule: any decision rule.
        outcomes: Y_1, Y_2, … (truthy = safe); only the first N_max are read.

    Returns:
        ``SequentialResult``: the decision, the stopping time N_π, S at N_π and the statistic
        per n (the trajectory).

    Raises:
        InvalidInputError: ``outcomes`` holds something that is not 0/1 or a bool.

    >>> from clearance.stats.rules import BayesianRule
    >>> result = run_sequential(BayesianRule(), [1] * 20 + [0] * 20)
    >>> result.decision.value, result.stopping_time
    ('reject', 30)
    """
    y = as_outcomes(outcomes)
    horizon = min(len(y), rule.max_rollouts)
    n = np.arange(1, horizon + 1)
    s = np.cumsum(y[:horizon], dtype=np.int64)
    codes = rule.decide_array(s, n) if horizon else np.array([], dtype=np.int8)
    decided = np.flatnonzero(codes != CONTINUE_CODE)  # stops(), for every n < N_max at once
    if decided.size:
        stop = int(decided[0]) + 1
        decision = Decision.from_code(codes[stop - 1])
        stopping_time: int | None = stop
    else:
        stop = horizon
        decision = Decision.CONTINUE
        stopping_time = rule.max_rollouts if horizon == rule.max_rollouts else None
    trajectory = [
        SequentialStep(int(k), int(sk), rule.statistic(int(sk), int(k)), Decision.from_code(ck))
        for k, sk, ck in zip(n[:stop], s[:stop], codes[:stop])
    ]
    successes = int(s[stop - 1]) if stop else 0
    return SequentialResult(
        decision=decision,
        stopping_time=stopping_time,
        successes=successes,
        failures=stop - successes,
        trajectory=trajectory,
        outcomes_ignored=len(y) - stop,
    )


@dataclass(frozen=True)
class CampaignDecision:
    """What a campaign's outcomes give under its rule: the numbers a stored summary must match."""

    decision: Decision
    stopping_time: int | None
    successes: int
    trials: int


def campaign_decision(rule: DecisionRule, outcomes: Iterable[object], *, fixed: bool) -> CampaignDecision:
    """The decision of a campaign over its outcomes Y_1, Y_2, … in index order (the contiguous
    prefix recorded so far): sequential, the rule run to its stopping time (eq:stopping_time);
    fixed, the same thresholds applied once to every outcome up to N_max. The one
    implementation a campaign decides by and every reader recomputes a stored decision with.

    >>> from clearance.stats.rules import BayesianRule
    >>> d = campaign_decision(BayesianRule(), [1] * 20 + [0] * 20, fixed=False)
    >>> d.decision.value, d.stopping_time, d.successes, d.trials
    ('reject', 30, 20, 30)
    """
    y = as_outcomes(outcomes)[: rule.max_rollouts]
    if fixed:
        n, s = len(y), int(y.sum())
        return CampaignDecision(rule.decide(s, n) if n else Decision.CONTINUE, n, s, n)
    seq = run_sequential(rule, y)
    trials = seq.stopping_time if seq.stopping_time is not None else len(y)
    return CampaignDecision(seq.decision, seq.stopping_time, int(y[:trials].sum()), trials)
