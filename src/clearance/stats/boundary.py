"""The approval boundary (the paper's fig:approval_boundary).

For a number of rollouts n, the approval probability and decision for every possible
S = 0 … n, and the smallest S that approves / largest that rejects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count
from clearance.stats.rules import APPROVE_CODE, Decision, DecisionRule


@dataclass(frozen=True)
class ApprovalBoundary:
    trials: int
    successes: np.ndarray
    statistic: np.ndarray
    decisions: list[Decision]
    min_successes_to_approve: int | None
    max_successes_to_reject: int | None


def approval_boundary(rule: DecisionRule, trials: int) -> ApprovalBoundary:
    """Statistic and decision for every S at n = ``trials`` (n ≤ the rule's horizon).

    Args:
        rule: any decision rule.
        trials: n, at most the rule's ``max_rollouts``.

    Returns:
        ``ApprovalBoundary``: the statistic (q_n for the Bayesian rule) and the decision for
        S = 0 … n, and ``min_successes_to_approve`` (None when no S approves at n).

    Raises:
        InvalidInputError: ``trials`` is not an integer in 0 … ``max_rollouts``.

    >>> from clearance.stats.rules import BayesianRule
    >>> approval_boundary(BayesianRule(), 100).min_successes_to_approve
    99
    """
    n = check_count("trials", trials, minimum=1)
    if n > rule.max_rollouts:
        raise InvalidInputError(expected(f"trials ≤ max rollouts = {rule.max_rollouts}", n))
    th = rule.thresholds()
    s = np.arange(n + 1)
    codes = rule.decide_array(s, np.full(n + 1, n))
    a, r = int(th.approve_min[n]), int(th.reject_max[n])
    return ApprovalBoundary(
        trials=n,
        successes=s,
        statistic=np.array([rule.statistic(int(k), n) for k in s]),
        decisions=[Decision.from_code(c) for c in codes],
        min_successes_to_approve=a if a <= n else None,
        max_successes_to_reject=r if r >= 0 else None,
    )


def first_approval(rule: DecisionRule, *, fixed: bool = False) -> int | None:
    """The smallest n ≤ N_max at which some outcome approves under ``rule`` (``fixed``: whether
    N_max itself approves, the only n a fixed campaign decides at), or None when none does.

    A rule monotone in S approves first when every rollout is safe, so the all-safe path
    S_n = n decides it.

    >>> from clearance.stats.rules import BayesianRule
    >>> first_approval(BayesianRule(max_rollouts=40)) is None   # 40/40: q = 1 − 0.95⁴¹ ≈ 0.878
    True
    >>> first_approval(BayesianRule())
    58
    """
    n = np.arange(1, rule.max_rollouts + 1)
    if fixed:
        n = n[-1:]
    approves = np.flatnonzero(rule.decide_array(n, n) == APPROVE_CODE)
    return int(n[approves[0]]) if approves.size else None


def smallest_approving_horizon(rule: DecisionRule) -> int | None:
    """The smallest N_max under which ``rule``, its horizon changed (``with_max_rollouts``) and
    nothing else, can approve — sequential or fixed alike, since the all-safe path's first
    approval is an N_max at which a fixed campaign approves too; None when no N_max up to the
    largest horizon a rule accepts does (a boundary table whose rows never approve).

    >>> from clearance.stats.rules import BayesianRule
    >>> smallest_approving_horizon(BayesianRule(max_rollouts=40))
    58
    """
    from clearance.stats.rules import MAX_HORIZON

    with_horizon = getattr(rule, "with_max_rollouts", None)
    return first_approval(rule if with_horizon is None else with_horizon(MAX_HORIZON))


def check_can_approve(rule: DecisionRule, *, fixed: bool = False) -> None:
    """Refuse, before any rollout, a rule and N_max under which no outcome approves (a campaign
    that can only reject or stay undecided), naming the smallest N_max that can approve.

    Raises:
        InvalidInputError: even N_max safe rollouts of N_max do not approve.
    """
    if first_approval(rule, fixed=fixed) is not None:
        return
    n = rule.max_rollouts
    smallest = smallest_approving_horizon(rule)
    why = f"even {n} safe rollouts of {n} do not approve"
    q_thresholds = getattr(rule, "q_thresholds", lambda: None)()
    if q_thresholds is not None:
        why += f" (q = {rule.statistic(n, n):.4f} < τ_A = {q_thresholds[0]:g})"
    fix = (f"the smallest N_max that can is {smallest}" if smallest is not None
           else "no N_max can: a lower p0 or τ_A, or another table, can")
    raise InvalidInputError(expected(f"a rule under which some outcome approves ({fix}; `clearance boundary` "
                                     "shows each n)", f"N_max = {n}: {why}"))


def earliest_stop(rule: DecisionRule, successes: int, trials: int) -> int:
    """The smallest n > ``trials`` at which the rule could stop, whatever the next outcomes, given
    S = ``successes`` of ``trials`` (N_max when no earlier n can): the rollouts beyond it are
    needed only if it does not stop there. The rule is monotone in S, so the all-safe path
    decides whether it can approve at n, and the all-unsafe path whether it can reject.

    >>> from clearance.stats.rules import BayesianRule
    >>> earliest_stop(BayesianRule(), 0, 0), earliest_stop(BayesianRule(), 30, 30)  # 30/30: four failures reject at 34
    (30, 34)
    """
    th = rule.thresholds()
    n = np.arange(trials + 1, rule.max_rollouts + 1)
    can = (th.approve_min[n] <= successes + (n - trials)) | (th.reject_max[n] >= successes)
    hits = np.flatnonzero(can)
    return int(n[hits[0]]) if hits.size else rule.max_rollouts
