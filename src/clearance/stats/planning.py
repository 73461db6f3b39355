"""Planning a validation campaign before running it (beyond the paper).

The Bayesian rule's decision at n does not depend on N_max (only whether it is forced
to stop), so one forward pass of the operating-characteristics programme to a large
horizon gives P(approve by n | p) for every candidate N_max at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_open_unit
from clearance.stats.operating import operating_characteristics
from clearance.stats.rules import BayesianRule, DecisionRule, PosteriorRule  # noqa: F401 - the doctests' rule


@dataclass(frozen=True)
class CampaignPlan:
    p: float
    expected_rollouts: float
    approve: float
    reject: float
    undecided: float
    saving: float


def plan_campaign(rule: DecisionRule, p: float) -> CampaignPlan:
    """E[N_π], P(approve), P(reject), P(undecided) and the saving for an assumed p.

    Args:
        rule: any decision rule.
        p: the assumed true capability, in [0, 1].

    Returns:
        ``CampaignPlan``: expected stopping time, decision probabilities, and the expected
        saving against running all N_max rollouts.

    Raises:
        InvalidInputError: ``p`` outside [0, 1].
    """
    p = check_open_unit("assumed p", p)
    oc = operating_characteristics(rule, [p])
    return CampaignPlan(
        p=p,
        expected_rollouts=float(oc.expected_rollouts[0]),
        approve=float(oc.approve[0]),
        reject=float(oc.reject[0]),
        undecided=float(oc.undecided[0]),
        saving=float(oc.saving(rule.max_rollouts)[0]),
    )


def smallest_max_rollouts(rule: PosteriorRule, p1: float, target: float, limit: int = 5000) -> int | None:
    """Smallest N_max ≥ N_min at which P(approve | p1) ≥ ``target``; None if beyond ``limit``.

    Args:
        rule: the Bayesian rule or a boundary table (its N_max is what varies; a table's rows
            past its own N_max decide nothing).
        p1: the capability at which approval should be likely.
        target: the required P(approve | p1).
        limit: the largest N_max tried.

    Returns:
        The smallest such N_max, or None when none ≤ ``limit`` reaches ``target``.

    Raises:
        InvalidInputError: ``p1`` or ``target`` outside (0, 1).

    >>> smallest_max_rollouts(BayesianRule(), p1=0.99, target=0.8)
    123
    """
    p1 = check_open_unit("p1", p1)
    target = check_open_unit("target approval probability", target)
    limit = check_count("limit", limit, minimum=1)
    if limit < rule.min_rollouts:
        raise InvalidInputError(expected(f"limit ≥ min rollouts = {rule.min_rollouts}", limit))
    oc = operating_characteristics(rule.with_max_rollouts(limit), [p1])
    reach = np.flatnonzero(oc.approve_by_n[0, rule.min_rollouts:] >= target)
    return int(reach[0]) + rule.min_rollouts if reach.size else None
