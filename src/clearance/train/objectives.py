"""Training objectives: what the policy is rewarded for (``clearance train --objective``).

- ``reward``: the domain's own reward (Gymnasium's, for the lander): today's zoo.
- ``spec``: the domain reward plus shaping derived from the ``SafetySpec`` alone, so it
  works for any domain:

  * an *event term* when a constraint's quantity first becomes known (the lander's
    quantities become known at touchdown, the contact fractions 25 steps later): inside
    the limit it pays ``event_bonus × (1 − ½·u)`` where ``u = |q − target| / δ`` is the
    used fraction of the limit (margin pays, so noise does not push a policy over the
    edge); outside it costs ``min(event_cap, event_penalty × excess)`` with the excess
    relative to δ. A quantity still unknown at the end of the episode (no touchdown)
    costs ``event_cap``.
  * *dense potential-based shaping* (Ng, Harada & Russell 1999: F = γΦ(s′) − Φ(s), which
    keeps the optimal policies of the base reward) toward the constraint set, where the
    simulator exposes ``shaping_state()`` → (current values of the record quantities,
    proximity weight in [0, 1] to the safety event); Φ = −dense_weight · proximity ·
    Σ_j min(3, |q_j − t_j| / δ_j).
  * a *terminal bonus* for a safe episode.

- ``lagrangian``: constrained RL in the Reward-Constrained Policy Optimization form
  (Tessler et al. 2019; PPO-Lagrangian): reward − Σ_j λ_j · scale · c_j with c_j = 1 when
  constraint j fails in the episode, and a learned multiplier per constraint updated by
  projected dual ascent on the observed violation rate against a cost limit:
  λ_j ← max(0, λ_j + lr · (rate_j − limit)). The spec shaping is kept, so the
  multipliers only have to buy what shaping does not.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass
from typing import Any

from clearance.errors import InvalidInputError, expected
from clearance.safety import Constraint, SafetySpec

OBJECTIVES = ("reward", "spec", "lagrangian")
#: Relative deviation beyond which the dense potential stops growing (one bad quantity must
#: not dominate the sum).
POTENTIAL_CLIP = 3.0


@dataclass(frozen=True)
class ShapingParameters:
    event_bonus: float = 20.0
    event_penalty: float = 30.0
    event_cap: float = 60.0
    dense_weight: float = 10.0
    safe_bonus: float = 100.0
    gamma: float = 0.999
    # lagrangian only
    cost_limit: float = 0.01
    multiplier_lr: float = 0.05
    cost_scale: float = 50.0
    multiplier_window: int = 200
    #: A multiplier's ceiling: an infeasible constraint must not drown the rest of the reward.
    multiplier_max: float = 4.0

    def describe(self) -> dict[str, Any]:
        return asdict(self)


def relative_use(c: Constraint, value: float | None) -> float:
    """How much of the constraint's allowance a value uses: ≤ 1 inside, > 1 outside, inf unknown."""
    if value is None or not math.isfinite(value):
        return math.inf
    scale = max(abs(c.bound), 1e-9)
    if c.kind == "abs_max":
        return abs(value - c.target) / scale
    if c.kind == "min":
        return 1.0 + (c.bound - value) / scale
    return 1.0 + (value - c.bound) / scale


def event_term(c: Constraint, value: float | None, p: ShapingParameters) -> float:
    u = relative_use(c, value)
    if not math.isfinite(u):
        return -p.event_cap
    if c.holds(value):
        return p.event_bonus * (1.0 - 0.5 * min(u, 1.0))
    return -min(p.event_cap, p.event_penalty * max(u - 1.0, 0.0))


class Multipliers:
    """The Lagrange multipliers λ_j, shared by every environment of one process."""

    def __init__(self, spec: SafetySpec, params: ShapingParameters) -> None:
        self.params = params
        self.values = dict.fromkeys(spec.names, 0.0)
        self._costs: dict[str, deque[float]] = {n: deque(maxlen=params.multiplier_window) for n in spec.names}

    def record(self, flags: dict[str, bool]) -> None:
        for name, ok in flags.items():
            self._costs[name].append(0.0 if ok else 1.0)

    def update(self) -> None:
        """One projected dual-ascent step from the recent violation rates."""
        p = self.params
        for name, costs in self._costs.items():
            if costs:
                rate = sum(costs) / len(costs)
                step = self.values[name] + p.multiplier_lr * (rate - p.cost_limit)
                self.values[name] = min(p.multiplier_max, max(0.0, step))

    def describe(self) -> dict[str, float]:
        return {k: round(v, 4) for k, v in self.values.items()}


class SpecShaping:
    """Per-episode shaping state of one environment (see the module docstring)."""

    def __init__(self, spec: SafetySpec, params: ShapingParameters, multipliers: Multipliers | None = None) -> None:
        self.spec, self.params, self.multipliers = spec, params, multipliers
        self._paid: set[str] = set()
        self._potential = 0.0

    def reset(self, sim: Any) -> None:
        self._paid = set()
        self._potential = self._phi(sim)

    def step(self, sim: Any, done: bool) -> float:
        """The shaping reward for the step just taken (added to the domain's reward)."""
        p = self.params
        bonus = 0.0
        known = sim.partial_record() if hasattr(sim, "partial_record") else {}
        for c in self.spec.constraints:
            if c.name not in self._paid and known.get(c.quantity) is not None:
                self._paid.add(c.name)
                bonus += event_term(c, known[c.quantity], p)
        phi = 0.0 if done else self._phi(sim)
        bonus += p.gamma * phi - self._potential
        self._potential = phi
        if done:
            bonus += self._terminal(sim)
        return bonus

    def _terminal(self, sim: Any) -> float:
        p = self.params
        record = sim.outcome().record
        bonus = sum(event_term(c, record.get(c.quantity), p)
                    for c in self.spec.constraints if c.name not in self._paid)
        flags, safe = self.spec.evaluate(record)
        if safe:
            bonus += p.safe_bonus
        if self.multipliers is not None:
            self.multipliers.record(flags)
            bonus -= p.cost_scale * sum(self.multipliers.values[n] for n, ok in flags.items() if not ok)
        return bonus

    def _phi(self, sim: Any) -> float:
        if not hasattr(sim, "shaping_state"):
            return 0.0
        values, proximity = sim.shaping_state()
        total = 0.0
        for c in self.spec.constraints:
            if c.quantity in values:
                total += min(POTENTIAL_CLIP, relative_use(c, values[c.quantity]))
        return -self.params.dense_weight * proximity * total


def check_objective(name: str) -> str:
    if name not in OBJECTIVES:
        raise InvalidInputError(expected(f"an objective among {list(OBJECTIVES)}", name))
    return name


def shaping_parameters(overrides: dict[str, Any]) -> ShapingParameters:
    """The default shaping with ``overrides`` (from ``--shaping KEY=VALUE``), checked."""
    known = ShapingParameters().describe()
    for key, value in overrides.items():
        if key not in known:
            raise InvalidInputError(expected(f"a shaping parameter among {sorted(known)}", key))
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InvalidInputError(expected(f"a finite number for shaping {key}", value))
    return ShapingParameters(**{**known, **overrides})
