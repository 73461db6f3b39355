"""The domain protocol and the domain registry."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from clearance._imports import import_attribute
from clearance.conditions import ConditionDistribution, ParameterRange
from clearance.errors import ConfigError, InvalidInputError, expected
from clearance.safety import SafetySpec

#: How an episode may end. ``no_touchdown``: the time limit came before any outcome event.
END_REASONS = ("rest", "crash", "out_of_bounds", "timeout", "no_touchdown", "error")


@dataclass
class EpisodeOutcome:
    """What a finished rollout produced, read from the true simulator state."""

    record: dict[str, float | None]
    reward: float
    length: int
    end_reason: str
    extra: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class EpisodeSimulator(Protocol):
    """One reusable environment slot of a worker: start an episode, step it, read the outcome."""

    def start(self, conditions: Mapping[str, Any], env_seed: int, noise_rng: np.random.Generator) -> np.ndarray:
        """Reset for operating condition ζ; return the observation the controller sees."""

    def step(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        """Advance one step; return (observation seen by the controller, episode over)."""

    def outcome(self) -> EpisodeOutcome:
        """The outcome record of the finished episode."""


@runtime_checkable
class Domain(Protocol):
    name: str
    observation_dim: int
    action_dim: int
    #: Named quantities of the outcome record a safety spec may constrain.
    outcome_quantities: tuple[str, ...]

    def presets(self) -> Mapping[str, ConditionDistribution]: ...
    def parameter_ranges(self) -> Mapping[str, ParameterRange]: ...
    def resolve_conditions(self, dist: ConditionDistribution) -> ConditionDistribution: ...
    def default_spec(self) -> SafetySpec: ...
    def make_simulator(self, render_mode: str | None = None) -> EpisodeSimulator: ...
    def builtin_controllers(self) -> Mapping[str, Callable[[], Any]]: ...


def resolve_with_base(dist: ConditionDistribution, presets: Mapping[str, ConditionDistribution],
                      ranges: Mapping[str, ParameterRange], default_base: str = "nominal") -> ConditionDistribution:
    """Fill ``dist`` from its base preset (``base = "…"`` in a file, else ``default_base``) and check
    every parameter against the domain's ranges: what most domains' ``resolve_conditions`` needs."""
    base = dist.base or default_base
    if base not in presets:
        raise ConfigError(expected(f"base among {sorted(presets)}", base))
    return dist.validate(ranges, defaults=presets[base].marginals)


def load_conditions(domain: Domain, name_or_path: str) -> ConditionDistribution:
    """A preset of ``domain`` by name, or a TOML file resolved against the domain's presets."""
    from pathlib import Path

    from clearance.conditions import load_distribution_toml

    presets = domain.presets()
    if name_or_path in presets:
        return domain.resolve_conditions(presets[name_or_path])
    path = Path(name_or_path)
    if path.suffix != ".toml" and not path.exists():
        raise ConfigError(expected(f"conditions among {sorted(presets)} or a .toml file", name_or_path))
    return domain.resolve_conditions(load_distribution_toml(path))


def _lunar_lander() -> Domain:
    from clearance.domains.lunar_lander import LunarLanderDomain

    return LunarLanderDomain()


def _cart_pole() -> Domain:
    from clearance.domains.cart_pole import CartPoleDomain

    return CartPoleDomain()


_BUILTIN: dict[str, Callable[[], Domain]] = {"lunar-lander": _lunar_lander, "cart-pole": _cart_pole}


def register_domain(name: str, factory: Callable[[], Domain]) -> None:
    _BUILTIN[name] = factory


def list_domains() -> list[str]:
    return sorted(_BUILTIN)


def get_domain(spec: str = "lunar-lander") -> Domain:
    """A built-in domain by name, or ``module:factory`` for a user's own."""
    if spec in _BUILTIN:
        domain = _BUILTIN[spec]()
    elif ":" in spec:
        _, factory = import_attribute(spec, "domain")
        domain = factory()
    else:
        raise InvalidInputError(expected(f"a domain among {list_domains()} or module:factory", spec))
    if not isinstance(domain, Domain):
        raise ConfigError(expected("a factory returning the Domain protocol", type(domain).__name__))
    return domain
