"""Operating-condition distributions G: named parameters, each fixed or random.

Generic: nothing here knows any environment. A domain names the parameters it accepts
and checks their ranges (``ParameterRange``); the distribution only samples.
"""

from clearance.conditions.distribution import (
    ConditionDistribution,
    Fixed,
    LogUniform,
    Normal,
    ParameterRange,
    TruncatedNormal,
    Uniform,
)
from clearance.conditions.files import load_distribution_toml, parse_distribution
from clearance.conditions.mixture import Mixture

__all__ = [
    "ConditionDistribution",
    "Fixed",
    "LogUniform",
    "Mixture",
    "Normal",
    "ParameterRange",
    "TruncatedNormal",
    "Uniform",
    "load_distribution_toml",
    "parse_distribution",
]
