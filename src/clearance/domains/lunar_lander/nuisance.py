"""LunarLander's nuisance by role: what Gymnasium draws from ``np_random``, and the sensor noise.

Gymnasium's ``lunar_lander.py`` (1.x) draws, from the generator ``reset(seed=env_seed)`` makes, in
this order: the terrain (one ``uniform(0, H/2, size=12)``), the initial push (two
``uniform(±INITIAL_RANDOM)``), with wind on the wind and turbulence phases (two
``integers(−9999, 9999)``); then at every step the engine dispersion (two ``uniform(−1, 1)``,
drawn whether an engine fires or not) — the first pair in ``reset`` itself, which ends with a
``step`` of its own (engines off: those two draws change nothing, and are in no bin). The simulator draws the sensor noise (six normals per
observation) from the rollout's noise stream.

:class:`DrawFeed` stands in for ``np_random`` in a steered rollout: it makes the same generator
Gymnasium would, takes every draw from it in Gymnasium's order, recognizes each call's role by its
signature, and hands the role its value — the generator's own, or, for a moved dispersion draw, the
tilted law's quantile at the same probability. A call it does not recognize is refused: a
Gymnasium that draws in another order would silently change what "the same nuisance" means
(``tests/domains/test_lander_nuisance.py`` pins the order against Gymnasium's own generator).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from clearance.domains.nuisance import NuisanceBins, NuisanceComponent, PathStatistics, Steering
from clearance.errors import DomainError, expected

COMPONENTS = (
    NuisanceComponent("terrain", "U(0, H/2) × 12 (H = 400/30), the pad's five flattened", "reset", "env_seed"),
    NuisanceComponent("initial_push", "U(−1000, 1000) × 2 (Gymnasium's INITIAL_RANDOM; replaced when "
                      "initial_state is drawn)", "reset", "env_seed"),
    NuisanceComponent("wind_phase", "integers in [−9999, 9999) × 2 (wind, turbulence; only with wind on)",
                      "reset", "env_seed"),
    NuisanceComponent("dispersion", "U(−1, 1) × 2 per step (along the thrust axis: ±50 % of the main engine's "
                      "impulse; across it)", "step", "env_seed", movable=True),
    NuisanceComponent("sensor_noise", "N(0, sensor_noise) × 6 per observation (obs[0:6])", "observation",
                      "noise_rng"),
)

#: Altitude bands (obs units) of a step before touchdown and in its contact window.
ALTITUDE_BANDS = (0.02, 0.05, 0.1, 0.2, 0.4)
ENGINES = ("off", "main", "side", "main+side")
PHASES = ("descent", "contact")
#: Step at which a dispersion draw is binned: phase × altitude band × engines firing. Steps after
#: the contact window are in no bin: the touchdown record is already fixed.
BINS = NuisanceBins(
    "lander-approach-v1", "dispersion", 2,
    tuple(f"{phase}, y<{band}, {engine}" if band != "top" else f"{phase}, y≥{ALTITUDE_BANDS[-1]}, {engine}"
          for phase in PHASES for band in (*ALTITUDE_BANDS, "top") for engine in ENGINES))

#: The signatures of Gymnasium's draws (lunar_lander.py 1.x): H/2 and INITIAL_RANDOM.
_TERRAIN_HIGH = 400 / 30 / 2
_INITIAL_RANDOM = 1000.0


def dispersion_bin(phase: int | None, altitude: float, main: bool, side: bool) -> int | None:
    """The bin of a step's dispersion draws (None: after the contact window)."""
    if phase is None:
        return None
    band = int(np.searchsorted(ALTITUDE_BANDS, altitude, side="right"))
    return (phase * (len(ALTITUDE_BANDS) + 1) + band) * len(ENGINES) + int(main) + 2 * int(side)


class DrawFeed:
    """Gymnasium's ``np_random`` for one steered episode, handing out each draw by its role."""

    def __init__(self, generator: np.random.Generator, steering: Steering) -> None:
        self._gen, self._steering = generator, steering
        self.statistics = PathStatistics(BINS.dims, BINS.count)
        self.reset_draws: dict[str, list[Any]] = {"terrain": [], "initial_push": [], "wind_phase": []}
        #: Set by the simulator before each step: the bin of this step's two dispersion draws.
        self.step_bin: int | None = None
        self._dim = 0

    def uniform(self, low: float = 0.0, high: float = 1.0, size: Any = None) -> Any:
        value = self._gen.uniform(low, high, size)
        if size is None and low == -1.0 and high == 1.0:
            return self._dispersion(float(value))
        if size is not None and np.shape(value) == (12,) and low == 0 and abs(high - _TERRAIN_HIGH) < 1e-12:
            self.reset_draws["terrain"].append(value.copy())  # Gymnasium flattens the pad in place
        elif size is None and low == -_INITIAL_RANDOM and high == _INITIAL_RANDOM:
            self.reset_draws["initial_push"].append(value)
        else:
            raise _unknown(f"uniform({low}, {high}, size={size})")
        return value

    def integers(self, low: int, high: int | None = None, size: Any = None, **kwargs: Any) -> Any:
        if (low, high, size, kwargs) != (-9999, 9999, None, {}):
            raise _unknown(f"integers({low}, {high}, size={size})")
        value = self._gen.integers(low, high)
        self.reset_draws["wind_phase"].append(value)
        return value

    @property
    def moved(self) -> bool:
        return self._steering.moved

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):  # copy, pickle and friends probe for these: not a draw
            raise AttributeError(name)
        raise _unknown(name)

    def _dispersion(self, value: float) -> float:
        """The step's next dispersion draw: the generator's own, transformed to the tilted law's
        quantile when moved (so each draw keeps its place in the stream whatever was moved)."""
        dim, self._dim = self._dim, 1 - self._dim
        b = self.step_bin
        if b is not None and self._steering.moved:
            value = self._steering.proposal.draw(dim, b, value)
        self.statistics.add(dim, b, value)
        return value


def _unknown(call: str) -> DomainError:
    return DomainError(expected("Gymnasium's LunarLander to draw its nuisance as clearance pins it (terrain, "
                                "initial push, wind phase, dispersion)", f"a call np_random.{call}"))
