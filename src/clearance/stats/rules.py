"""Decision rules on a stream of Bernoulli safety outcomes.

Every rule here decides from the pair (n, S_n) alone and is *monotone in S_n*: at each
n it approves for S_n ≥ a_n, rejects for S_n ≤ r_n and continues in between. That
shared shape is what lets one dynamic programme (``operating.py``) give the exact
operating characteristics of any of them, and lets one body of evidence be judged by
all of them.

- :class:`BayesianRule` — the paper's rule (eq:sequential_decision_rule, eq:stopping_time).
- :class:`EmpiricalRule` — plug-in p̂_N ≥ p0 at a fixed N.
- :class:`ClopperPearsonRule` — one-sided exact lower bound ≥ p0 at a fixed N.
- :class:`SuccessRunRule` — zero-failure demonstration, n = ⌈ln(1−C)/ln R⌉.
- :class:`SPRTRule` — Wald's sequential probability ratio test, truncated at N_max.
- :class:`BoundaryRule` — a table of failure boundaries a(n), r(n) (the optimal test's form).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_open_unit
from clearance.stats.boundary_rule import BoundaryRule
from clearance.stats.frequentist_rules import (
    ClopperPearsonRule,
    EmpiricalRule,
    SPRTRule,
    SuccessRunRule,
    success_run_length,
)
from clearance.stats.posterior import BetaPrior
from clearance.stats.rule_base import (
    APPROVE_CODE,
    CONTINUE_CODE,
    MAX_HORIZON,
    REJECT_CODE,
    Decision,
    DecisionRule,
    PosteriorRule,
    Thresholds,
    capped_min_rollouts,
    check_horizon,
)


class BayesianRule(PosteriorRule):
    """The paper's sequential rule (eq:sequential_decision_rule).

    Approve when q_n ≥ τ_A, reject when q_n ≤ τ_R, continue otherwise; no decision before
    N_min; at N_max an undecided campaign stops with "continue". Defaults are the paper's
    tab:validation_parameters.

    >>> rule = BayesianRule()
    >>> rule.decide(successes=30, trials=30).value   # q_30 = 1 − 0.95³¹ ≈ 0.80
    'continue'
    >>> rule.decide(successes=25, trials=30).value
    'reject'
    """

    name = "bayes"

    def __init__(
        self,
        p0: float = 0.95,
        tau_accept: float = 0.95,
        tau_reject: float = 0.05,
        prior: BetaPrior | None = None,
        min_rollouts: int = 30,
        max_rollouts: int = 100,
    ) -> None:
        self.p0 = check_open_unit("p0", p0)
        self.tau_accept = check_open_unit("tau-accept", tau_accept)
        self.tau_reject = check_open_unit("tau-reject", tau_reject)
        if self.tau_reject >= self.tau_accept:
            raise InvalidInputError(
                expected(f"tau-reject < tau-accept = {self.tau_accept}", self.tau_reject)
            )
        self.prior = prior if prior is not None else BetaPrior()
        self.min_rollouts, self.max_rollouts = check_horizon(min_rollouts, max_rollouts)

    def decide_array(self, successes: np.ndarray, trials: np.ndarray) -> np.ndarray:
        q = self.approval_probability_array(trials, successes)
        code = np.where(q >= self.tau_accept, APPROVE_CODE, np.where(q <= self.tau_reject, REJECT_CODE, CONTINUE_CODE))
        return np.where(np.asarray(trials) >= self.min_rollouts, code, CONTINUE_CODE).astype(np.int8)

    def parameters(self) -> dict[str, Any]:
        return {
            "p0": self.p0,
            "tau_accept": self.tau_accept,
            "tau_reject": self.tau_reject,
            "prior_alpha": self.prior.alpha,
            "prior_beta": self.prior.beta,
            "min_rollouts": self.min_rollouts,
            "max_rollouts": self.max_rollouts,
        }

    def with_max_rollouts(self, max_rollouts: int) -> BayesianRule:
        return BayesianRule(self.p0, self.tau_accept, self.tau_reject, self.prior,
                            min(self.min_rollouts, max_rollouts), max_rollouts)

    def q_thresholds(self) -> tuple[float, float]:
        return self.tau_accept, self.tau_reject

    def thresholds_text(self) -> str:
        return (f"τ_A = {self.tau_accept:g}, τ_R = {self.tau_reject:g}, N_min = {self.min_rollouts}, "
                f"N_max = {self.max_rollouts}")


#: The rule registry: name → class (its ``from_parameters`` rebuilds a described rule).
RULES: dict[str, type[DecisionRule]] = {
    cls.name: cls for cls in (BayesianRule, EmpiricalRule, ClopperPearsonRule, SuccessRunRule, SPRTRule, BoundaryRule)}
RULE_NAMES = tuple(RULES)


def rule_from_description(description: dict[str, Any]) -> DecisionRule:
    """The rule of ``rule.describe()`` (``{"rule": name, **parameters}``).

    Args:
        description: a rule's ``describe()`` (as a ledger stores it).

    Returns:
        The rule, equal to the one described.

    Raises:
        InvalidInputError: an unknown rule name or parameters it does not take.

    >>> rule_from_description(BayesianRule().describe()) == BayesianRule()
    True
    """
    params = dict(description)
    name = params.pop("rule", "bayes")
    if name not in RULES:
        raise InvalidInputError(expected(f"a rule among {list(RULES)}", name))
    return RULES[name].from_parameters(params)


__all__ = ["APPROVE_CODE", "CONTINUE_CODE", "MAX_HORIZON", "REJECT_CODE", "RULES", "RULE_NAMES", "BayesianRule",
           "BoundaryRule", "ClopperPearsonRule", "Decision", "DecisionRule", "EmpiricalRule", "PosteriorRule",
           "SPRTRule", "SuccessRunRule", "Thresholds", "capped_min_rollouts", "check_horizon",
           "rule_from_description", "success_run_length"]
