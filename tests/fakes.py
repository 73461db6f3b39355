"""A configurable fake domain (in the spirit of Gymnasium's GenericTestEnv).

Episodes are a 1-D walk whose outcome is decided by the seed, and faults can be forced:
a crash at step k, a NaN observation, an exception from step or start.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from clearance.conditions import ConditionDistribution, ParameterRange, Uniform
from clearance.domains.base import EpisodeOutcome
from clearance.safety import Constraint, SafetySpec


@dataclass
class FaultPlan:
    crash_at: dict[int, int] = field(default_factory=dict)  # rollout index -> step
    nan_obs_at: dict[int, int] = field(default_factory=dict)
    raise_at: dict[int, int] = field(default_factory=dict)
    raise_on_start: set[int] = field(default_factory=set)


class FakeSimulator:
    def __init__(self, plan: FaultPlan) -> None:
        self.plan = plan

    def start(self, conditions, env_seed, noise_rng):
        self.index = int(conditions["index_hint"]) if "index_hint" in conditions else None
        self.rng = np.random.default_rng(env_seed)
        self.length = int(self.rng.integers(5, 40))
        self.drift = float(conditions["drift"])
        self.x = 0.0
        self.steps = 0
        self.reward = 0.0
        self.end_reason = None
        self.key = env_seed
        if self.key in self.plan.raise_on_start:
            raise RuntimeError("forced failure on start")
        return np.array([self.x, 0.0], dtype=np.float32)

    def step(self, action):
        self.steps += 1
        if self.plan.raise_at.get(self.key) == self.steps:
            raise RuntimeError("forced failure in step")
        self.x += float(action[0]) * 0.01 + self.drift + float(self.rng.normal(0, 0.02))
        self.reward += -abs(self.x)
        obs = np.array([self.x, self.steps / 100], dtype=np.float32)
        if self.plan.nan_obs_at.get(self.key) == self.steps:
            obs[0] = np.nan
        if self.plan.crash_at.get(self.key) == self.steps:
            self.end_reason = "crash"
        elif self.steps >= self.length:
            self.end_reason = "rest"
        return obs, self.end_reason is not None

    def outcome(self):
        record = {"x": self.x if self.end_reason == "rest" else None}
        return EpisodeOutcome(record=record, reward=self.reward, length=self.steps, end_reason=self.end_reason)


class FakeDomain:
    name = "fake"
    observation_dim = 2
    action_dim = 1
    outcome_quantities = ("x",)

    def __init__(self, plan: FaultPlan | None = None) -> None:
        self.plan = plan or FaultPlan()

    def presets(self):
        return {"default": ConditionDistribution("default", {"drift": Uniform(-0.01, 0.01)})}

    def parameter_ranges(self):
        return {"drift": ParameterRange(-1, 1)}

    def resolve_conditions(self, dist):
        return dist.validate(self.parameter_ranges())

    def load_conditions(self, name):
        return self.presets()[name]

    def default_spec(self):
        return SafetySpec("fake", (Constraint("centred", "x", "abs_max", 0.15),))

    def make_simulator(self, render_mode=None):
        return FakeSimulator(self.plan)

    def builtin_controllers(self):
        return {"zero": ZeroController}


class ZeroController:
    observation_dim = 2
    action_dim = 1

    def act(self, observations, generators=None):
        return np.zeros((len(observations), 1))


class CenteringController(ZeroController):
    def act(self, observations, generators=None):
        return -np.asarray(observations)[:, :1] * 5.0


class FaultyController(ZeroController):
    """Raises, returns NaN or a wrong shape when it sees a chosen x sign pattern."""

    def __init__(self, mode: str, when) -> None:
        self.mode, self.when = mode, when

    def act(self, observations, generators=None):
        obs = np.asarray(observations)
        out = np.zeros((len(obs), 1))
        bad = np.array([self.when(o) for o in obs], dtype=bool)
        if bad.any():
            if self.mode == "raise":
                raise ValueError("controller exploded")
            if self.mode == "nan":
                out[bad] = np.nan
            if self.mode == "shape":
                return np.zeros((len(obs), 3))
        return out


def env_seed_of(master_seed: int, index: int) -> int:
    """The env seed rollout ``index`` gets: fault plans are keyed by it."""
    from clearance.rollout.seeds import rollout_seeds

    return rollout_seeds(master_seed, index).env_seed
