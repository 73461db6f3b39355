"""A stateful controller: the tuned landing heuristic plus an integrator and a sensor filter.

Wind pushes the lander sideways for the whole descent; a memoryless law reacts only to
where the lander is now, an integral term to where it has been. Sensor noise makes the
derivative terms jumpy; a first-order low-pass filter smooths the observation first.
Both need memory *per rollout*, which is what the controller protocol's ``reset(slots)``
and ``act(..., slots=...)`` give::

    clearance validate --controller examples.pid_integrator:PIDLander --conditions paper

The engine keeps each rollout in one slot for its whole life and calls ``reset([slot])``
when a rollout starts there; ``slots[b]`` says whose state row b uses. Every row is
computed on its own, so a rollout's evidence is the same whatever shares its batch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clearance.domains.lunar_lander import TunedHeuristicController

#: The controller's behaviour is this file (its default identity); nothing else is read.
CLEARANCE_IDENTITY = "pid-integrator v1: code only"


class PIDLander:
    observation_dim = 8
    action_dim = 2

    def __init__(self, k_integral: float = 0.02, smoothing: float = 0.5, dt: float = 1.0 / 50.0) -> None:
        self.base = TunedHeuristicController()
        self.k_integral = k_integral
        self.smoothing = smoothing
        self.dt = dt
        self._integral: dict[int, float] = {}
        self._filtered: dict[int, np.ndarray] = {}

    def reset(self, slots: Sequence[int]) -> None:
        for s in slots:
            self._integral[s] = 0.0
            self._filtered.pop(s, None)

    def act(self, observations: np.ndarray, generators=None, slots: Sequence[int] | None = None) -> np.ndarray:
        obs = np.asarray(observations, dtype=np.float64)
        rows = list(slots) if slots is not None else list(range(len(obs)))
        smoothed = np.empty_like(obs)
        bias = np.empty(len(obs))
        for b, s in enumerate(rows):
            prev = self._filtered.get(s, obs[b])
            # Filter the continuous sensors; leg contacts (6, 7) pass through unfiltered.
            f = prev + self.smoothing * (obs[b] - prev)
            f[6:] = obs[b, 6:]
            self._filtered[s] = f
            smoothed[b] = f
            self._integral[s] = float(np.clip(self._integral.get(s, 0.0) + f[0] * self.dt, -2.0, 2.0))
            bias[b] = self._integral[s]
        actions = self.base.act(smoothed)
        # Integral action on lateral drift: lean against where the wind has been pushing.
        actions[:, 1] = np.clip(actions[:, 1] - self.k_integral * 20.0 * bias, -1.0, 1.0)
        return actions
