"""A domain whose failure is decided by its per-step nuisance, with a closed-form probability.

Twenty steps; each draws u_t ~ U(−1, 1) from the environment's own generator (as Gymnasium's
LunarLander draws its dispersion) and the walk moves x += u_t; the rollout fails when x > 8 at
the end. ζ (a ~ U(0, 1)) changes nothing, so no proposal over ζ can help, and
P(fail) = P(Σ u_t > 8) is the Irwin–Hall tail below. The draws are movable, binned by the half
of the walk they fall in, written with the public types a plug-in author has
(``clearance.domains.nuisance``).
"""

from __future__ import annotations

from fractions import Fraction
from math import comb, factorial

import numpy as np

from clearance.conditions import ConditionDistribution, ParameterRange, Uniform
from clearance.domains.base import EpisodeOutcome
from clearance.domains.nuisance import NUISANCE_KEY, NuisanceBins, NuisanceComponent, PathStatistics
from clearance.safety import Constraint, SafetySpec

STEPS, LIMIT = 20, 8.0
BINS = NuisanceBins("walk-halves-v1", "step", 1, ("first half", "second half"))


def failure_probability(steps: int = STEPS, limit: float = LIMIT) -> float:
    """P(Σ_{t ≤ steps} U_t > limit), U_t ~ U(−1, 1): the Irwin–Hall tail at (steps + limit)/2, exactly."""
    s = Fraction(steps + Fraction(limit), 2)
    cdf = sum((-1) ** k * comb(steps, k) * (s - k) ** steps for k in range(int(s) + 1)) / factorial(steps)
    return float(1 - cdf)


class _Walk:
    def __init__(self) -> None:
        self.steering = None

    def steer(self, steering):
        self.steering = steering

    def start(self, conditions, env_seed, noise_rng):
        self.gen = np.random.default_rng(env_seed)
        self.current, self.steering = self.steering, None
        self.stats = PathStatistics(BINS.dims, BINS.count)
        self.x, self.steps, self.reward = 0.0, 0, 0.0
        return np.zeros(2, dtype=np.float32)

    def step(self, action):
        u = float(self.gen.uniform(-1.0, 1.0))
        b = 0 if self.steps < STEPS // 2 else 1
        if self.current is not None:
            if self.current.moved:
                u = self.current.proposal.draw(0, b, u)
            self.stats.add(0, b, u)
        self.x += u
        self.steps += 1
        return np.array([self.x, self.steps / STEPS], dtype=np.float32), self.steps >= STEPS

    def outcome(self):
        extra = {} if self.current is None else {NUISANCE_KEY: self.stats.to_json("step", self.current.moved)}
        return EpisodeOutcome(record={"x": self.x}, reward=-self.x, length=self.steps, end_reason="rest",
                              extra=extra)


class WalkDomain:
    name = "walk"
    observation_dim = 2
    action_dim = 1
    outcome_quantities = ("x",)
    nuisance_components = (NuisanceComponent("step", "U(−1, 1) per step", "step", "env_seed", movable=True),)
    nuisance_bins = BINS

    def presets(self):
        return {"default": ConditionDistribution("default", {"a": Uniform(0.0, 1.0)})}

    def parameter_ranges(self):
        return {"a": ParameterRange(0.0, 1.0)}

    def resolve_conditions(self, dist):
        return dist.validate(self.parameter_ranges())

    def default_spec(self):
        return SafetySpec("walk", (Constraint("below", "x", "max", LIMIT),))

    def make_simulator(self, render_mode=None):
        return _Walk()

    def builtin_controllers(self):
        from tests.fakes import ZeroController

        return {"zero": ZeroController}
