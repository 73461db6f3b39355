"""What a verdict is judged by beyond its campaign's rule: real outcomes, or regimes.

``validate --real-outcomes FILE`` judges the simulated evidence with field outcomes on the real
system's capability (``real.py``); ``validate --regimes SPLIT`` judges it regime by regime
(``regimes.py``). Either is read and checked against the rule before anything is probed or run,
and both doors (the CLI and ``clearance.validate``) go through :meth:`Judgement.of`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from clearance.errors import InvalidInputError, expected
from clearance.rollout.regimes import RegimeSplit, parse_regimes
from clearance.stats.rules import DecisionRule


@dataclass(frozen=True)
class Judgement:
    """Real outcomes (with the prior on the simulator's discount) or a split of G into regimes;
    neither: the campaign's own decision stands."""

    real: Sequence[bool] | None = None
    discount_prior: tuple[float, float] = (1.0, 1.0)
    regimes: RegimeSplit | None = None

    @classmethod
    def of(cls, rule: DecisionRule, *, real_outcomes: Any = None, discount_prior: tuple[float, float] = (1.0, 1.0),
           regimes: str | RegimeSplit | None = None) -> Judgement:
        """Read and check what the verdict will be judged by, refusing bad input before any rollout."""
        if real_outcomes is not None and regimes is not None:
            raise InvalidInputError(expected("either real outcomes or regimes (--real-outcomes, --regimes)", "both"))
        if real_outcomes is not None:
            from clearance.runs.real import check_real_rule, read_real_outcomes
            from clearance.stats.sim_to_real import check_discount_prior

            check_real_rule(rule)
            check_discount_prior(discount_prior)
            return cls(real=read_real_outcomes(real_outcomes), discount_prior=tuple(discount_prior))  # type: ignore[arg-type]
        if regimes is not None:
            from clearance.stats.regime_sequential import regime_bayes_rule

            regime_bayes_rule(rule)
            return cls(regimes=parse_regimes(regimes) if isinstance(regimes, str) else regimes)
        return cls()

    def bound(self, conditions: Any) -> Judgement:
        """With the campaign's conditions (a parameter the regimes split on must be drawn; a
        mixture's components are its regimes)."""
        if self.regimes is None:
            return self
        self.regimes.check_conditions(conditions)
        return replace(self, regimes=self.regimes.bound(conditions))
