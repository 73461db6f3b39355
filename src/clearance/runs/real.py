"""``validate --real-outcomes``: the campaign's simulated evidence and a few real trials, judged
together on the capability of the real system (``stats/sim_to_real.py``: a normalized power
prior whose discount is learned from how well the two agree).

The decision on p_real uses the campaign rule's own p0, prior and thresholds (approve when
q_real ≥ τ_A, reject when q_real ≤ τ_R, else continue: more real trials are needed). It is the
deployment decision: with real outcomes, the command's exit code is this decision's.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from clearance.errors import InvalidInputError, expected
from clearance.runs.field import FieldOutcome, bounded_lines, read_field_outcomes
from clearance.stats.rules import BayesianRule, DecisionRule
from clearance.stats.sim_to_real import sim_to_real

__all__ = ["RealVerdict", "check_real_rule", "read_real_outcomes", "real_verdict"]


@dataclass(frozen=True)
class RealVerdict:
    decision: str
    real_successes: int
    real_trials: int
    #: q_real = P(p_real ≥ p0 | simulated and real outcomes), and 1 − q_real.
    approval_probability: float
    false_approval_risk: float
    discount_mean: float
    posterior_mean: float
    effective_sim_trials: float
    discount_prior: tuple[float, float]
    model: str = "normalized power prior"

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "discount_prior": list(self.discount_prior)}


def read_real_outcomes(source: str | Path | Sequence[bool] | Sequence[int]) -> list[bool]:
    """Real outcomes from a file of field outcomes (JSON Lines or CSV, ``runs/field.py``) or a
    sequence of booleans / 0-1 integers."""
    if isinstance(source, (str, Path)):
        path = Path(source)
        if not path.is_file():
            raise InvalidInputError(expected("a file of real outcomes (JSON Lines or CSV with a safe column)", str(path)))
        with open(path, encoding="utf-8") as fh:
            return [o.safe for o in read_field_outcomes(bounded_lines(fh))]
    outcomes = list(source)
    bad = [o for o in outcomes if not (isinstance(o, bool) or (isinstance(o, int) and o in (0, 1)))]
    if bad:
        raise InvalidInputError(expected("real outcomes that are booleans (or 0 / 1)", bad[0]))
    return [bool(o) for o in outcomes]


def check_real_rule(rule: DecisionRule) -> BayesianRule:
    """The rule real outcomes are judged by: a bayes rule (its p0, prior, τ_A and τ_R)."""
    if not isinstance(rule, BayesianRule):
        raise InvalidInputError(expected("real outcomes with a bayes rule (its τ_A and τ_R decide on p_real)",
                                         f"a {rule.name} rule"))
    return rule


def real_verdict(sim_successes: int, sim_trials: int, rule: DecisionRule, real: Sequence[bool] | Iterable[FieldOutcome],
                 discount_prior: tuple[float, float] = (1.0, 1.0)) -> RealVerdict:
    rule = check_real_rule(rule)
    safe = [o.safe if isinstance(o, FieldOutcome) else bool(o) for o in real]
    s_r, n_r = sum(safe), len(safe)
    got = sim_to_real(sim_successes, sim_trials, s_r, n_r, rule.p0, prior=rule.prior, discount_prior=discount_prior)
    q = got.approval_probability
    decision = "approve" if q >= rule.tau_accept else "reject" if q <= rule.tau_reject else "continue"
    return RealVerdict(decision, s_r, n_r, q, got.false_approval_risk, got.discount_mean, got.posterior_mean,
                       got.effective_sim_trials, (float(discount_prior[0]), float(discount_prior[1])))
