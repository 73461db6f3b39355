"""The calibration domain: rollouts that are Bernoulli(p) draws, p known exactly.

A rollout is one step: the simulator draws u ~ U[0, 1) from the rollout's own noise stream
of the seed tree and the rollout is safe iff u < p, where p is the operating condition
``capability`` (set by the preset or a conditions file). So P(safe) = p to the resolution of
a double (2⁻⁵³), every outcome is reproducible from the ledger like any other, and repeated
campaigns measure how often a rule approves at a known p — the guarantees measured rather
than computed (``bench/calibration.py``, the study's calibration section).

The controller plays no part in the outcome. ``candidate-1`` … ``candidate-100`` are
interchangeable controllers with distinct identities, so ``clearance select`` can be run on
k candidates that are all exactly at one p.

``bernoulli_outcomes`` reproduces the draws without the engine (the same seed-tree child),
for the calibration's thousands of campaigns; a test checks it against real campaigns.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from clearance._spawned import first_uniforms
from clearance.conditions import ConditionDistribution, Fixed, ParameterRange
from clearance.domains.base import EndReason, EpisodeOutcome, PresetDomain
from clearance.safety import Constraint, SafetySpec

OUTCOME_QUANTITIES = ("draw", "capability", "failed")
#: The noise stream of a rollout's seed-tree node (``rollout_seeds``: condition, env, noise, controller).
NOISE_CHILD = 2
CANDIDATES = 100

RANGES = {"capability": ParameterRange(0.0, 1.0, description="P(safe) of every rollout")}
PRESETS = {f"p{p:.2f}": ConditionDistribution(f"p{p:.2f}", {"capability": Fixed(p)})
           for p in (0.90, 0.93, 0.95, 0.97, 0.99)}
SPEC = SafetySpec("bernoulli", (Constraint("bernoulli", "failed", "max", 0.0),))


class BernoulliSimulator:
    def start(self, conditions: Mapping[str, Any], env_seed: int, noise_rng: np.random.Generator) -> np.ndarray:
        self._p = float(conditions["capability"])
        self._u = float(noise_rng.random())
        self.steps, self.reward = 0, 0.0
        return np.zeros(1, dtype=np.float32)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        self.steps = 1
        return np.zeros(1, dtype=np.float32), True

    def outcome(self) -> EpisodeOutcome:
        failed = not self._u < self._p
        return EpisodeOutcome(record={"draw": self._u, "capability": self._p, "failed": float(failed)},
                              reward=0.0 if failed else 1.0, length=1, end_reason="failure" if failed else "success")


class IdleController:
    """Does nothing: in this domain the outcome does not depend on the action."""

    LAW, LAW_VERSION = "idle", 1

    observation_dim = 1
    action_dim = 1

    def __init__(self, number: int = 0) -> None:
        self.name = f"candidate-{number}" if number else "idle"

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None) -> np.ndarray:
        return np.zeros((len(observations), 1))


def bernoulli_outcomes(master_seed: int, rollouts: int, capability: float) -> np.ndarray:
    """Outcome i (1 safe) of a calibration campaign with ``master_seed``, for i < ``rollouts``,
    drawn exactly as ``BernoulliSimulator`` draws it in a campaign."""
    return (first_uniforms(master_seed, np.arange(rollouts), NOISE_CHILD) < capability).astype(np.int8)


class CalibrationDomain(PresetDomain):
    name = "calibration"
    default_conditions = "p0.95"
    observation_dim = 1
    action_dim = 1
    outcome_quantities = OUTCOME_QUANTITIES
    end_reasons = {"success": EndReason("the draw fell below the capability"),
                   "failure": EndReason("the draw fell at or above the capability")}
    #: Before the domain declared its own words it borrowed the lander's.
    renamed_end_reasons = {"rest": "success", "crash": "failure"}
    PRESETS, RANGES, SPEC, BASE = PRESETS, RANGES, SPEC, "p0.95"

    def make_simulator(self, render_mode: str | None = None) -> BernoulliSimulator:
        return BernoulliSimulator()

    def builtin_controllers(self) -> Mapping[str, Callable[[], Any]]:
        named: dict[str, Callable[[], Any]] = {"idle": IdleController}
        named.update({f"candidate-{j}": functools.partial(IdleController, j) for j in range(1, CANDIDATES + 1)})
        return named


__all__ = ["CalibrationDomain", "bernoulli_outcomes"]
