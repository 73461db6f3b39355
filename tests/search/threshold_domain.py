"""A domain whose answer is known: one step, and the outcome q = a + noise fails when q > 0.7.

Parameters a, b, c ~ U(0, 1) (b and c change nothing); the sensor-noise stream adds
N(0, noise²) to q. So P(fail) = P(a + ε > limit), failure depends on a alone, and the
nuisance matters only as much as ``noise``. ``kind = "random"``: failure is decided by the
nuisance alone (q = noise draw), so no search over ζ can help.
"""

from __future__ import annotations

import numpy as np

from clearance.conditions import ConditionDistribution, ParameterRange, Uniform
from clearance.domains.base import EpisodeOutcome
from clearance.safety import Constraint, SafetySpec


class _Sim:
    def __init__(self, domain: "ThresholdDomain") -> None:
        self.d = domain

    def start(self, conditions, env_seed, noise_rng):
        eps = float(noise_rng.normal(0.0, 1.0))
        if self.d.kind == "random":
            self.q = float(noise_rng.uniform())
        else:
            self.q = float(conditions["a"]) + self.d.noise * eps
        self.steps = 0
        return np.array([float(conditions["a"]), float(conditions["b"])], dtype=np.float32)

    def step(self, action):
        self.steps += 1
        return np.zeros(2, dtype=np.float32), True

    def outcome(self):
        return EpisodeOutcome(record={"q": self.q}, reward=-self.q, length=self.steps, end_reason="rest")


class ThresholdDomain:
    name = "threshold"
    observation_dim = 2
    action_dim = 1
    outcome_quantities = ("q",)

    def __init__(self, limit: float = 0.7, noise: float = 0.01, kind: str = "threshold") -> None:
        self.limit, self.noise, self.kind = limit, noise, kind

    def presets(self):
        return {"default": ConditionDistribution("default", {k: Uniform(0.0, 1.0) for k in "abc"})}

    def parameter_ranges(self):
        return {k: ParameterRange(0.0, 1.0) for k in "abc"}

    def resolve_conditions(self, dist):
        return dist.validate(self.parameter_ranges())

    def load_conditions(self, name):
        return self.presets()[name]

    def default_spec(self):
        return SafetySpec("threshold", (Constraint("below", "q", "max", self.limit),))

    def make_simulator(self, render_mode=None):
        return _Sim(self)

    def builtin_controllers(self):
        from tests.fakes import ZeroController

        return {"zero": ZeroController}


def settings(domain: ThresholdDomain | None = None, seed: int = 0, ledger=None, workers: int = 1, conditions=None):
    from clearance.domains.registry import register_domain
    from clearance.policies import load_controller
    from clearance.search.runner import SearchSettings

    domain = domain or ThresholdDomain()
    register_domain("threshold", lambda: domain)  # audit and replay find it by its name
    controller = load_controller("zero", domain)
    return SearchSettings(domain=domain, controller=controller, conditions=conditions or domain.presets()["default"],
                          spec=domain.default_spec(), master_seed=seed, workers=workers, ledger=ledger)
