"""A distribution over operating conditions ζ, sampled with an explicit Generator."""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from clearance.errors import ConfigError, expected


class Marginal(Protocol):
    def sample(self, rng: np.random.Generator) -> float: ...
    def support(self) -> tuple[float, float]: ...
    def density(self, x: np.ndarray) -> np.ndarray: ...
    #: The quantile function: ζ = F⁻¹(u) maps the unit interval onto the marginal, so a
    #: search over [0, 1]^d covers G's support with G's own weighting (u ~ U(0, 1) ⇒ ζ ~ G).
    def ppf(self, u: np.ndarray) -> np.ndarray: ...
    def describe(self) -> Any: ...


def _number(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)):
        raise ConfigError(expected(f"a finite number for {name}", value))
    return float(value)


@dataclass(frozen=True)
class Fixed:
    value: float | bool

    def sample(self, rng: np.random.Generator) -> float | bool:
        return self.value

    def support(self) -> tuple[float, float]:
        v = float(self.value)
        return v, v

    def density(self, x: np.ndarray) -> np.ndarray:
        # A point mass: "density" 1 where equal (importance weights need a common base).
        return (np.asarray(x, dtype=float) == float(self.value)).astype(float)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return np.full(np.shape(u), float(self.value))

    def describe(self) -> Any:
        return self.value


@dataclass(frozen=True)
class Uniform:
    low: float
    high: float

    def __post_init__(self) -> None:
        if not self.low <= self.high:
            raise ConfigError(expected("uniform low ≤ high", [self.low, self.high]))

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high)) if self.high > self.low else self.low

    def support(self) -> tuple[float, float]:
        return self.low, self.high

    def density(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.high == self.low:
            return (x == self.low).astype(float)
        return np.where((x >= self.low) & (x <= self.high), 1.0 / (self.high - self.low), 0.0)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return self.low + np.asarray(u, dtype=float) * (self.high - self.low)

    def describe(self) -> Any:
        return {"uniform": [self.low, self.high]}


@dataclass(frozen=True)
class Normal:
    mean: float
    std: float

    def __post_init__(self) -> None:
        if not self.std > 0:
            raise ConfigError(expected("normal std > 0", self.std))

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.normal(self.mean, self.std))

    def support(self) -> tuple[float, float]:
        return -math.inf, math.inf

    def density(self, x: np.ndarray) -> np.ndarray:
        z = (np.asarray(x, dtype=float) - self.mean) / self.std
        return np.exp(-0.5 * z * z) / (self.std * math.sqrt(2 * math.pi))

    def ppf(self, u: np.ndarray) -> np.ndarray:
        from scipy.special import ndtri  # here: a CLI start need not load scipy

        return self.mean + self.std * ndtri(np.asarray(u, dtype=float))

    def describe(self) -> Any:
        return {"normal": [self.mean, self.std]}


@dataclass(frozen=True)
class TruncatedNormal:
    """N(mean, std²) restricted to [low, high]: the cross-entropy method's proposal family,
    kept inside G's support (a stress distribution emitted by ``clearance falsify``)."""

    mean: float
    std: float
    low: float
    high: float

    def __post_init__(self) -> None:
        if not self.std > 0:
            raise ConfigError(expected("truncnormal std > 0", self.std))
        if not self.low < self.high:
            raise ConfigError(expected("truncnormal low < high", [self.low, self.high]))

    def _standard(self) -> tuple[float, float]:
        return (self.low - self.mean) / self.std, (self.high - self.mean) / self.std

    def sample(self, rng: np.random.Generator) -> float:
        # Inverse CDF: one uniform per draw, as for the other marginals (a stable stream).
        return float(self.ppf(np.asarray(rng.uniform())))

    def support(self) -> tuple[float, float]:
        return self.low, self.high

    def density(self, x: np.ndarray) -> np.ndarray:
        from scipy.stats import truncnorm

        a, b = self._standard()
        return np.asarray(truncnorm.pdf(np.asarray(x, dtype=float), a, b, loc=self.mean, scale=self.std))

    def ppf(self, u: np.ndarray) -> np.ndarray:
        from scipy.stats import truncnorm

        a, b = self._standard()
        x = np.asarray(truncnorm.ppf(np.asarray(u, dtype=float), a, b, loc=self.mean, scale=self.std))
        return np.clip(x, self.low, self.high)

    def describe(self) -> Any:
        return {"truncnormal": [self.mean, self.std, self.low, self.high]}


@dataclass(frozen=True)
class LogUniform:
    low: float
    high: float

    def __post_init__(self) -> None:
        if not 0 < self.low <= self.high:
            raise ConfigError(expected("loguniform 0 < low ≤ high", [self.low, self.high]))

    def sample(self, rng: np.random.Generator) -> float:
        return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))

    def support(self) -> tuple[float, float]:
        return self.low, self.high

    def density(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        span = math.log(self.high / self.low)
        with np.errstate(divide="ignore", invalid="ignore"):
            d = 1.0 / (x * span)
        return np.where((x >= self.low) & (x <= self.high), d, 0.0)

    def ppf(self, u: np.ndarray) -> np.ndarray:
        return np.exp(math.log(self.low) + np.asarray(u, dtype=float) * math.log(self.high / self.low))

    def describe(self) -> Any:
        return {"loguniform": [self.low, self.high]}


def parse_marginal(name: str, spec: object) -> Marginal:
    """``0.5`` / ``true`` (fixed), ``{uniform = [a, b]}``, ``{normal = [m, s]}``, ``{loguniform = [a, b]}``,
    ``{truncnormal = [m, s, low, high]}``."""
    if isinstance(spec, bool):
        return Fixed(spec)
    if isinstance(spec, numbers.Real):
        return Fixed(_number(name, spec))
    if isinstance(spec, Mapping) and len(spec) == 1:
        (kind, args), = spec.items()
        makers: dict[str, Callable[[float, float], Marginal]] = {"uniform": Uniform, "normal": Normal,
                                                                 "loguniform": LogUniform}
        if kind == "fixed":
            return parse_marginal(name, args)
        if kind == "truncnormal":
            if not isinstance(args, (list, tuple)) or len(args) != 4:
                raise ConfigError(expected(f"{name} = {{truncnormal = [mean, std, low, high]}}", spec))
            return TruncatedNormal(*(_number(name, a) for a in args))
        if kind in makers:
            if not isinstance(args, (list, tuple)) or len(args) != 2:
                raise ConfigError(expected(f"{name} = {{{kind} = [a, b]}}", spec))
            return makers[kind](_number(name, args[0]), _number(name, args[1]))
        raise ConfigError(expected(f"{name} as fixed, uniform, normal, loguniform or truncnormal", kind))
    raise ConfigError(expected(f"{name} as a number, true/false or {{uniform = [a, b]}}", spec))


@dataclass(frozen=True)
class ParameterRange:
    """The values a domain accepts for one parameter (closed or open bounds)."""

    low: float = -math.inf
    high: float = math.inf
    open_low: bool = False
    open_high: bool = False
    boolean: bool = False
    description: str = ""

    def check(self, name: str, marginal: Marginal) -> None:
        if self.boolean:
            if not (isinstance(marginal, Fixed) and isinstance(marginal.value, bool)):
                raise ConfigError(expected(f"{name} to be true or false", marginal.describe()))
            return
        if isinstance(marginal, Fixed) and isinstance(marginal.value, bool):
            raise ConfigError(expected(f"{name} to be a number", marginal.value))
        lo, hi = marginal.support()
        bad_low = lo <= self.low if self.open_low else lo < self.low
        bad_high = hi >= self.high if self.open_high else hi > self.high
        if bad_low or bad_high:
            left = "(" if self.open_low else "["
            right = ")" if self.open_high else "]"
            raise ConfigError(expected(f"{name} within {left}{self.low:g}, {self.high:g}{right}", marginal.describe()))


@dataclass(frozen=True)
class ConditionDistribution:
    """G: a product of independent marginals over named parameters.

    >>> g = ConditionDistribution("demo", {"wind_power": Uniform(0, 8), "enable_wind": Fixed(True)})
    >>> zeta = g.sample(np.random.default_rng(0))
    >>> sorted(zeta), 0 <= zeta["wind_power"] <= 8
    (['enable_wind', 'wind_power'], True)
    """

    name: str
    marginals: Mapping[str, Marginal]
    #: A preset this distribution overrides (resolved by the domain), or None.
    base: str | None = None

    def sample(self, rng: np.random.Generator) -> dict[str, Any]:
        # Sorted order: the draw for a parameter does not depend on how the file lists them.
        return {k: self.marginals[k].sample(rng) for k in sorted(self.marginals)}

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "parameters": {k: self.marginals[k].describe() for k in sorted(self.marginals)}}

    def log_density(self, conditions: Mapping[str, np.ndarray]) -> np.ndarray:
        """Log density of a batch of conditions (columns by name), for importance weights."""
        total = None
        for k in sorted(self.marginals):
            if k not in conditions:
                raise ConfigError(expected(f"conditions to include {k!r}", sorted(conditions)))
            with np.errstate(divide="ignore"):
                term = np.log(self.marginals[k].density(np.asarray(conditions[k], dtype=float)))
            total = term if total is None else total + term
        return total if total is not None else np.zeros(0)

    def validate(self, ranges: Mapping[str, ParameterRange], defaults: Mapping[str, Marginal] | None = None
                 ) -> ConditionDistribution:
        """Check names and ranges against a domain; fill missing parameters from ``defaults``."""
        unknown = sorted(set(self.marginals) - set(ranges))
        if unknown:
            raise ConfigError(expected(f"condition parameters among {sorted(ranges)}", unknown[0]))
        merged = dict(defaults or {})
        merged.update(self.marginals)
        for k, m in merged.items():
            ranges[k].check(k, m)
        return ConditionDistribution(self.name, merged)
