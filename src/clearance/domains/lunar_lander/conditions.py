"""Operating-condition presets and parameter ranges of the landing domain.

Presets (subsec:uncertainty, subsec:simulation_environment):

- ``nominal`` — Gymnasium's defaults: gravity −10, no wind, the usual random initial
  push, engine gains 1, no sensor noise.
- ``paper`` — gravity U(−11, −9); wind on, wind_power U(0, 8), turbulence_power
  U(0, 0.8); main and side engine gains U(0.85, 1.15); sensor noise N(0, 0.01) on
  obs[0:6]; the initial state (normalized obs units) drawn instead of the random push:
  x0 U(±0.3), y0 U(1.0, 1.5), vx0 U(±0.5), vz0 U(−0.5, 0.2), θ0 U(±0.2), ω0 U(±0.2).
- ``stress`` — a harder shift of ``paper`` for distribution-shift studies: stronger wind
  and turbulence, wider gains, more noise and a wider initial state.
"""

from __future__ import annotations

import math

from clearance.conditions import ConditionDistribution, Fixed, ParameterRange, Uniform
from clearance.conditions.distribution import Marginal
from clearance.domains.base import resolve_with_base
from clearance.errors import ConfigError, expected

INITIAL_STATE_KEYS = ("x0", "y0", "vx0", "vz0", "theta0", "omega0")

PARAMETER_RANGES: dict[str, ParameterRange] = {
    # Gymnasium asserts −12 < gravity < 0; wind and turbulence: its recommended ranges.
    "gravity": ParameterRange(-12.0, 0.0, open_low=True, open_high=True, description="m/s², Box2D world gravity"),
    "enable_wind": ParameterRange(boolean=True, description="wind and turbulence on"),
    "wind_power": ParameterRange(0.0, 20.0, description="peak lateral wind force"),
    "turbulence_power": ParameterRange(0.0, 2.0, description="peak rotational turbulence"),
    "main_engine_gain": ParameterRange(0.5, 1.5, description="scale of MAIN_ENGINE_POWER"),
    "side_engine_gain": ParameterRange(0.5, 1.5, description="scale of SIDE_ENGINE_POWER"),
    "sensor_noise": ParameterRange(0.0, 0.5, description="std of Gaussian noise on obs[0:6]"),
    "initial_state": ParameterRange(boolean=True, description="draw the initial state instead of the random push"),
    "x0": ParameterRange(-0.9, 0.9, description="initial x (obs units; |x| ≥ 1 is out of bounds)"),
    "y0": ParameterRange(0.2, 2.0, description="initial altitude (obs units)"),
    "vx0": ParameterRange(-3.0, 3.0, description="initial horizontal speed (obs units)"),
    "vz0": ParameterRange(-3.0, 3.0, description="initial vertical speed (obs units)"),
    "theta0": ParameterRange(-math.pi / 2, math.pi / 2, description="initial pitch (rad)"),
    "omega0": ParameterRange(-3.0, 3.0, description="initial pitch rate (obs units)"),
}

_NOMINAL: dict[str, Marginal] = {
    "gravity": Fixed(-10.0),
    "enable_wind": Fixed(False),
    "wind_power": Fixed(0.0),
    "turbulence_power": Fixed(0.0),
    "main_engine_gain": Fixed(1.0),
    "side_engine_gain": Fixed(1.0),
    "sensor_noise": Fixed(0.0),
    "initial_state": Fixed(False),
}

_PAPER: dict[str, Marginal] = {
    "gravity": Uniform(-11.0, -9.0),
    "enable_wind": Fixed(True),
    "wind_power": Uniform(0.0, 8.0),
    "turbulence_power": Uniform(0.0, 0.8),
    "main_engine_gain": Uniform(0.85, 1.15),
    "side_engine_gain": Uniform(0.85, 1.15),
    "sensor_noise": Fixed(0.01),
    "initial_state": Fixed(True),
    "x0": Uniform(-0.3, 0.3),
    "y0": Uniform(1.0, 1.5),
    "vx0": Uniform(-0.5, 0.5),
    "vz0": Uniform(-0.5, 0.2),
    "theta0": Uniform(-0.2, 0.2),
    "omega0": Uniform(-0.2, 0.2),
}

_STRESS: dict[str, Marginal] = {
    **_PAPER,
    "gravity": Uniform(-11.5, -8.5),
    "wind_power": Uniform(0.0, 12.0),
    "turbulence_power": Uniform(0.0, 1.5),
    "main_engine_gain": Uniform(0.8, 1.2),
    "side_engine_gain": Uniform(0.8, 1.2),
    "sensor_noise": Fixed(0.02),
    "x0": Uniform(-0.4, 0.4),
    "vx0": Uniform(-0.7, 0.7),
    "vz0": Uniform(-0.7, 0.2),
    "theta0": Uniform(-0.3, 0.3),
    "omega0": Uniform(-0.3, 0.3),
}

PRESETS: dict[str, ConditionDistribution] = {
    "nominal": ConditionDistribution("nominal", _NOMINAL),
    "paper": ConditionDistribution("paper", _PAPER),
    "stress": ConditionDistribution("stress", _STRESS),
}


def resolve_conditions(dist: ConditionDistribution) -> ConditionDistribution:
    """Fill a (file) distribution from its base preset (default ``nominal``) and check it."""
    marginals = dict(resolve_with_base(dist, PRESETS, PARAMETER_RANGES).marginals)
    initial = marginals["initial_state"]
    given = [k for k in INITIAL_STATE_KEYS if k in marginals]
    if isinstance(initial, Fixed) and initial.value is True:
        missing = [k for k in INITIAL_STATE_KEYS if k not in marginals]
        if missing:
            raise ConfigError(expected("every initial-state parameter with initial_state = true", f"{missing[0]} missing"))
    elif given:
        raise ConfigError(expected(f"initial_state = true when {given[0]} is given", False))
    return ConditionDistribution(dist.name, marginals)
