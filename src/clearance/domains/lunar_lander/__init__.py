"""The landing domain: Gymnasium LunarLander-v3 as the reference testbed — continuous
(``lunar-lander``) and with its four discrete engines (``lunar-lander-discrete``), under the
same operating conditions ζ (the engine gains scale the discrete engines' power)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from clearance.conditions import ConditionDistribution, ParameterRange
from clearance.domains.base import ActionSpace, EndReason, EpisodeSimulator
from clearance.domains.lunar_lander.conditions import PARAMETER_RANGES, PRESETS, resolve_conditions
from clearance.domains.lunar_lander.heuristics import (
    ExpertHeuristicController,
    HeuristicController,
    SecondExpertHeuristicController,
    TunedHeuristicController,
    discrete,
    random_continuous,
    random_discrete,
)
from clearance.domains.lunar_lander.nuisance import BINS, COMPONENTS
from clearance.domains.lunar_lander.spec import OUTCOME_QUANTITIES, PAPER_SPEC
from clearance.safety import SafetySpec


class LunarLanderDomain:
    """Landing a 2-D vehicle; safe iff the six touchdown constraints hold together."""

    name = "lunar-lander"
    default_conditions = "paper"
    env_id = "LunarLander-v3"
    observation_dim = 8
    action_dim = 2
    outcome_quantities = OUTCOME_QUANTITIES
    end_reasons = {
        "rest": EndReason("came to rest: the lander went to sleep on the ground (Gymnasium's `not awake`)"),
        "crash": EndReason("the body touched the ground, or the simulation went out of its world (game over)"),
        "out_of_bounds": EndReason("flew out of the viewport sideways (|x| ≥ 1)"),
        "timeout": EndReason("the 1000-step limit, after a touchdown", truncated=True),
        "no_touchdown": EndReason("the 1000-step limit, before any touchdown", truncated=True),
    }
    #: Where a discrete-action controller goes when no --domain is given.
    discrete_variant: str | None = "lunar-lander-discrete"
    #: The nuisance by role (``domains/nuisance.py``), and how the movable dispersion's steps are binned.
    nuisance_components = COMPONENTS
    nuisance_bins = BINS

    def presets(self) -> Mapping[str, ConditionDistribution]:
        return PRESETS

    def parameter_ranges(self) -> Mapping[str, ParameterRange]:
        return PARAMETER_RANGES

    def resolve_conditions(self, dist: ConditionDistribution) -> ConditionDistribution:
        return resolve_conditions(dist)

    def default_spec(self) -> SafetySpec:
        return PAPER_SPEC

    def make_simulator(self, render_mode: str | None = None) -> EpisodeSimulator:
        from clearance.domains.lunar_lander.env import LunarLanderSimulator

        return LunarLanderSimulator(render_mode=render_mode)

    def builtin_controllers(self) -> Mapping[str, Callable[[], Any]]:
        return {
            "heuristic": HeuristicController,
            "tuned-heuristic": TunedHeuristicController,
            "expert-heuristic": ExpertHeuristicController,
            "expert-heuristic-2": SecondExpertHeuristicController,
            "random": random_continuous,
        }


class LunarLanderDiscreteDomain(LunarLanderDomain):
    """LunarLander-v3's discrete engines (0 off, 1 left, 2 main, 3 right) under the same ζ and spec."""

    name = "lunar-lander-discrete"
    action_dim = 1
    action_space = ActionSpace("discrete", n=4)
    discrete_variant = None

    def make_simulator(self, render_mode: str | None = None) -> EpisodeSimulator:
        from clearance.domains.lunar_lander.env import LunarLanderSimulator

        return LunarLanderSimulator(render_mode=render_mode, continuous=False)

    def builtin_controllers(self) -> Mapping[str, Callable[[], Any]]:
        return {
            "heuristic": discrete(HeuristicController),
            "tuned-heuristic": discrete(TunedHeuristicController),
            "expert-heuristic": discrete(ExpertHeuristicController),
            "expert-heuristic-2": discrete(SecondExpertHeuristicController),
            "random": random_discrete,
        }


__all__ = ["ExpertHeuristicController", "HeuristicController", "LunarLanderDiscreteDomain", "LunarLanderDomain",
           "PAPER_SPEC", "PRESETS", "SecondExpertHeuristicController", "TunedHeuristicController"]
