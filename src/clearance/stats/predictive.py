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
from clearance.stats.operating import band_programme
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

    Args:
        rule: any decision rule.
        successes, trials: the evidence so far (S, n), n ≤ N_max.
        prior: the prior of the predictive (see above).

    Returns:
        ``PredictiveProbability``: P(approve), P(reject), P(undecided at N_max) under the
        Beta-binomial predictive, the expected further rollouts, and the decision now.

    Raises:
        InvalidInputError: counts that are not integers with 0 ≤ S ≤ n ≤ N_max.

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

    def predictive_safe(n: int, lo: int, width: int) -> np.ndarray:
        # Rollout n is safe with the posterior mean given S_{n−1}: (α0 + S) / (α0 + β0 + n − 1).
        return ((a0 + np.arange(lo, lo + width)) / (a0 + b0 + n - 1))[None, None, :]

    approve_pmf, reject_pmf, left = band_programme(th.approve_min[None, :], th.reject_max[None, :],
                                                   np.ones((1, 1, 1)), lo=s0, start=n0, success=predictive_safe)
    approve, reject, undecided = float(approve_pmf.sum()), float(reject_pmf.sum()), float(left.sum())
    extra = np.arange(rule.max_rollouts + 1) - n0
    expected_extra = float(((approve_pmf + reject_pmf)[0, 0] * extra).sum()) + (rule.max_rollouts - n0) * undecided
    return PredictiveProbability(
        approve=float(approve),
        reject=float(reject),
        undecided=undecided,
        expected_additional_rollouts=float(expected_extra),
        current_decision=current,
    )
