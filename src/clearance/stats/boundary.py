"""The approval boundary (the paper's fig:approval_boundary).

For a number of rollouts n, the approval probability and decision for every possible
S = 0 … n, and the smallest S that approves / largest that rejects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count
from clearance.stats.rules import Decision, DecisionRule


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
    codes = rule.decide_array(np.full(n + 1, n), s)
    a, r = int(th.approve_min[n]), int(th.reject_max[n])
    return ApprovalBoundary(
        trials=n,
        successes=s,
        statistic=np.array([rule.statistic(int(k), n) for k in s]),
        decisions=[Decision.from_code(c) for c in codes],
        min_successes_to_approve=a if a <= n else None,
        max_successes_to_reject=r if r >= 0 else None,
    )
