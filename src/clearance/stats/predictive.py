"""Predictive probability of approval: "are more rollouts worth it?" (beyond the paper).

From the evidence (S, n) so far, the remaining outcomes are exchangeable under the
posterior predictive: given k further safe rollouts out of m, the next is safe with
probability (α0 + S + k) / (α0 + β0 + n + m) — a Pólya urn, whose m-step law is the
beta-binomial. A dynamic programme over the urn's lattice, stopping paths where the rule
decides, gives the exact probability that continuing to N_max ends in approve, reject or
undecided.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_counts
from clearance.stats.posterior import BetaPrior
from clearance.stats.rules import Decision, DecisionRule


@dataclass(frozen=True)
class PredictiveProbability:
    """P(final decision | evidence so far) if validation continues to the horizon."""

    approve: float
    reject: float
    undecided: float
    expected_additional_rollouts: float
    current_decision: Decision

    @property
    def already_decided(self) -> bool:
        return self.current_decision is not Decision.CONTINUE


def predictive_probability(
    rule: DecisionRule, successes: int, trials: int, prior: BetaPrior | None = None
) -> PredictiveProbability:
    """Probability that continuing from (S, n) to N_max ends in each decision.

    ``prior`` defaults to the rule's own prior (Bayesian rule) or Beta(1, 1).

    >>> from clearance.stats.rules import BayesianRule
    >>> pp = predictive_probability(BayesianRule(), successes=30, trials=30)
    >>> round(pp.approve + pp.reject + pp.undecided, 12)
    1.0
    """
    s0, n0 = check_counts(successes, trials)
    if n0 > rule.max_rollouts:
        raise InvalidInputError(expected(f"trials ≤ max rollouts = {rule.max_rollouts}", n0))
    if prior is None:
        prior = getattr(rule, "prior", None) or BetaPrior()
    current = rule.decide(s0, n0)
    if current is not Decision.CONTINUE or n0 == rule.max_rollouts:
        final = {Decision.APPROVE: (1.0, 0.0, 0.0), Decision.REJECT: (0.0, 1.0, 0.0)}.get(current, (0.0, 0.0, 1.0))
        return PredictiveProbability(*final, expected_additional_rollouts=0.0, current_decision=current)
    th = rule.thresholds()
    a0, b0 = prior.alpha, prior.beta
    cont = np.ones(1)  # mass over S = lo … lo + len − 1 among continuing paths
    lo = s0
    approve = reject = 0.0
    expected_extra = 0.0
    for n in range(n0 + 1, rule.max_rollouts + 1):
        s_prev = np.arange(lo, lo + cont.size)
        p_safe = (a0 + s_prev) / (a0 + b0 + n - 1)
        new = np.zeros(cont.size + 1)
        new[:-1] += cont * (1.0 - p_safe)
        new[1:] += cont * p_safe
        hi = lo + cont.size
        a, r = int(th.approve_min[n]), int(th.reject_max[n])
        stopped = 0.0
        if a <= hi:
            mass = new[max(a, lo) - lo:].sum()
            approve += mass
            stopped += mass
        if r >= lo:
            mass = new[: min(r, hi) - lo + 1].sum()
            reject += mass
            stopped += mass
        expected_extra += (n - n0) * stopped
        keep_lo, keep_hi = max(lo, r + 1), min(hi, a - 1)
        if keep_lo > keep_hi:
            cont = np.zeros(0)
            break
        cont = new[keep_lo - lo: keep_hi - lo + 1]
        lo = keep_lo
    undecided = float(cont.sum())
    expected_extra += (rule.max_rollouts - n0) * undecided
    return PredictiveProbability(
        approve=float(approve),
        reject=float(reject),
        undecided=undecided,
        expected_additional_rollouts=float(expected_extra),
        current_decision=current,
    )
