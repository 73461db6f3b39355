"""The decision that weighs what a wrong answer costs: the Bayes-optimal stopping rule (beyond the
paper, which leaves false rejection "to future decision-theoretic extensions").

A rollout costs c; approving a controller whose p < p0 costs L_A; rejecting one whose p ≥ p0
costs L_R. Under the Beta prior, after n rollouts with S safe, the posterior expected loss of
stopping is

    approve: L_A · P(p < p0 | S, n),        reject: L_R · P(p ≥ p0 | S, n),

and continuing costs c plus the expected value of the next state, the next outcome drawn from
the posterior predictive P(Y = 1 | S, n) = (α0 + S) / (α0 + β0 + n). Backward induction from
N_max (where the rule must stop) gives the value V(n, S) and the optimal action at every state
exactly (Bellman; DeGroot 1970, ch. 12): the rule of least Bayes risk among *all* rules of at
most N_max rollouts. Its action regions are intervals in S at each n (approve for S high,
reject for S low — checked, not assumed), so it is a boundary table every command accepts.

``expected_loss`` gives the Bayes risk of any rule under the same prior and costs, by a forward
programme over (n, S) with the prior predictive: the paper's rule, the optimal test and this one
are compared exactly. A campaign undecided at N_max deploys nothing and is counted as a rejection.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_open_unit, check_positive_finite
from clearance.stats.posterior import BetaPrior
from clearance.stats.rules import APPROVE_CODE, REJECT_CODE, BoundaryRule, DecisionRule

__all__ = ["BayesRiskDesign", "Costs", "bayes_risk_rule", "expected_loss"]

#: The largest N_max backward induction is run to (its cost is O(N_max²): 1 s at 1,000, 31 s at 5,000 here).
MAX_HORIZON = 5_000


@dataclass(frozen=True)
class Costs:
    """c per rollout, L_A for a false approval, L_R for a false rejection, the capability p0 and
    the prior they are weighed under."""

    per_rollout: float
    false_approval: float
    false_rejection: float
    p0: float = 0.95
    prior: BetaPrior = BetaPrior()

    def __post_init__(self) -> None:
        check_open_unit("p0", self.p0)
        for name in ("false_approval", "false_rejection"):
            check_positive_finite(f"the loss of a {name.replace('_', ' ')}", getattr(self, name))
        if not (np.isfinite(self.per_rollout) and self.per_rollout >= 0):
            raise InvalidInputError(expected("a cost per rollout ≥ 0", self.per_rollout))

    def stopping_losses(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(approve, reject) posterior expected losses at n for S = 0 … n."""
        s = np.arange(n + 1)
        a, b = self.prior.alpha + s, self.prior.beta + (n - s)
        return (self.false_approval * special.betainc(a, b, self.p0),
                self.false_rejection * special.betaincc(a, b, self.p0))


@dataclass(frozen=True)
class BayesRiskDesign:
    rule: BoundaryRule
    costs: Costs
    #: The Bayes risk of the rule (its value before the first rollout, which it always takes).
    expected_loss: float
    #: What stopping before any rollout would cost: approve blind, reject blind.
    loss_without_rollouts: tuple[float, float]


def _continue_value(costs: Costs, n: int, nxt: np.ndarray) -> np.ndarray:
    s = np.arange(n + 1)
    pred = (costs.prior.alpha + s) / (costs.prior.alpha + costs.prior.beta + n)
    return costs.per_rollout + pred * nxt[1:] + (1.0 - pred) * nxt[:-1]


def bayes_risk_rule(costs: Costs, max_rollouts: int) -> BayesRiskDesign:
    """The Bayes-optimal rule of at most ``max_rollouts`` rollouts (module docstring).

    >>> d = bayes_risk_rule(Costs(0.0005, 1.0, 0.2, prior=BetaPrior(9, 0.3)), 171)
    >>> round(d.expected_loss, 4), d.expected_loss < min(d.loss_without_rollouts)
    (0.0498, True)
    """
    big_n = check_count("max rollouts", max_rollouts, minimum=1)
    if big_n > MAX_HORIZON:
        raise InvalidInputError(expected(f"max rollouts ≤ {MAX_HORIZON} for backward induction", big_n))
    approve_max, reject_min = [0] * big_n, [0] * big_n
    value = np.minimum(*costs.stopping_losses(big_n))
    for n in range(big_n, 0, -1):
        a_loss, r_loss = costs.stopping_losses(n)
        c_loss = _continue_value(costs, n, value) if n < big_n else np.full(n + 1, np.inf)
        value = np.minimum(np.minimum(a_loss, r_loss), c_loss)
        approve_max[n - 1], reject_min[n - 1] = _boundary(a_loss, r_loss, c_loss, value, n)
    root = float(_continue_value(costs, 0, value)[0])
    blind = tuple(float(x[0]) for x in costs.stopping_losses(0))
    rule = BoundaryRule(costs.p0, approve_max, reject_min, prior=costs.prior)
    return BayesRiskDesign(rule, costs, root, blind)  # type: ignore[arg-type]


#: Losses within this relative distance of the least are ties (equal in exact arithmetic).
TIE = 1e-12


def _boundary(a_loss: np.ndarray, r_loss: np.ndarray, c_loss: np.ndarray, best: np.ndarray, n: int
              ) -> tuple[int, int]:
    """a(n), r(n) in failures: approve on the largest set of S from n down where approving is
    optimal, reject on the largest set from 0 up where rejecting is (ties broken so that the
    regions are intervals, which changes no value); every S between must be one where continuing
    is optimal — checked, not assumed."""
    eps = TIE * (1.0 + np.abs(best))
    ok_a, ok_r, ok_c = a_loss <= best + eps, r_loss <= best + eps, c_loss <= best + eps
    s_approve = n + 1  # approve for S ≥ s_approve
    while s_approve > 0 and ok_a[s_approve - 1]:
        s_approve -= 1
    s_reject = -1  # reject for S ≤ s_reject
    while s_reject + 1 < s_approve and ok_r[s_reject + 1]:
        s_reject += 1
    if not ok_c[s_reject + 1:s_approve].all():
        raise InvalidInputError(expected(f"optimal actions that are intervals in S at n = {n}",
                                         "approve, reject and continue interleaved"))
    return n - s_approve, n - s_reject


def expected_loss(rule: DecisionRule, costs: Costs, *, fixed: bool = False) -> float:
    """The Bayes risk E[c·N + L_A·1{approve, p < p0} + L_R·1{reject or undecided, p ≥ p0}] of
    ``rule`` under ``costs.prior``, exactly: a forward programme over (n, S), each state reached
    with its prior-predictive probability, losses taken where the rule stops (``fixed``: decided
    once at N_max)."""
    big_n = rule.max_rollouts
    alpha, beta = costs.prior.alpha, costs.prior.beta
    mass = np.array([1.0])  # P(reach (n, S) without having stopped), S = 0 … n
    total = 0.0
    for n in range(1, big_n + 1):
        s_prev = np.arange(n)
        pred = (alpha + s_prev) / (alpha + beta + n - 1)
        mass = np.concatenate([mass * (1 - pred), [0.0]]) + np.concatenate([[0.0], mass * pred])
        total += costs.per_rollout * float(mass.sum())
        if fixed and n < big_n:
            continue
        code = rule.decide_array(np.arange(n + 1), np.full(n + 1, n))
        a_loss, r_loss = costs.stopping_losses(n)
        approve, reject = code == APPROVE_CODE, code == REJECT_CODE
        if n == big_n:
            reject = ~approve  # undecided at N_max: nothing deployed
        total += float(np.sum(mass[approve] * a_loss[approve]) + np.sum(mass[reject] * r_loss[reject]))
        mass = np.where(approve | reject, 0.0, mass)
    return total
