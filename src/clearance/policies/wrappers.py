"""The observation pipeline a checkpoint was trained behind, rebuilt around its policy.

SB3 and RL Zoo train a policy behind ``VecNormalize`` (observation statistics) and
``VecFrameStack`` (the last k observations side by side); the policy alone, on raw
observations, is another controller. These wrappers apply the same transformations, in
RL Zoo's order (normalize, then stack), in numpy, row by row.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from clearance.policies.base import is_stateful


class _Wrapper:
    """Forward the controller protocol (state included) to ``inner`` after ``transform``."""

    def __init__(self, inner: Any, observation_dim: int) -> None:
        self.inner = inner
        self.observation_dim = observation_dim
        self.action_dim = getattr(inner, "action_dim", None)
        self._inner_stateful = is_stateful(inner)

    def _forward(self, x: np.ndarray, generators: Any, slots: Sequence[int] | None) -> np.ndarray:
        if self._inner_stateful:
            return self.inner.act(x, generators, slots=slots)
        return self.inner.act(x, generators)


class NormalizeObservations(_Wrapper):
    """SB3 ``VecNormalize`` at evaluation time: ``clip((obs − mean) / sqrt(var + ε), −c, c)``."""

    def __init__(self, inner: Any, mean: np.ndarray, var: np.ndarray, epsilon: float, clip_obs: float) -> None:
        super().__init__(inner, int(np.shape(mean)[0]))
        self.mean = np.asarray(mean, dtype=np.float64)
        self.scale = np.sqrt(np.asarray(var, dtype=np.float64) + float(epsilon))
        self.clip_obs = float(clip_obs)
        if self._inner_stateful:
            self.reset = inner.reset

    def act(self, observations: np.ndarray, generators: Any = None, slots: Sequence[int] | None = None) -> np.ndarray:
        x = np.clip((np.asarray(observations, dtype=np.float64) - self.mean) / self.scale, -self.clip_obs, self.clip_obs)
        # SB3 hands the policy float32 observations: round as it does.
        return self._forward(x.astype(np.float32), generators, slots)


class FrameStack(_Wrapper):
    """SB3 ``VecFrameStack`` for vector observations: the last ``n_stack`` frames, oldest first,
    zeros before the first (a rollout's stack starts empty at its reset)."""

    def __init__(self, inner: Any, n_stack: int, frame_dim: int) -> None:
        super().__init__(inner, frame_dim)
        self.n_stack = int(n_stack)
        self.frame_dim = int(frame_dim)
        self._stacks: dict[int, np.ndarray] = {}

    def reset(self, slots: Sequence[int]) -> None:
        for s in slots:
            self._stacks[s] = np.zeros(self.n_stack * self.frame_dim, dtype=np.float32)
        if self._inner_stateful:
            self.inner.reset(slots)

    def act(self, observations: np.ndarray, generators: Any = None, slots: Sequence[int] | None = None) -> np.ndarray:
        obs = np.asarray(observations, dtype=np.float32)
        rows = list(slots) if slots is not None else list(range(len(obs)))
        stacked = np.empty((len(obs), self.n_stack * self.frame_dim), dtype=np.float32)
        for b, s in enumerate(rows):
            stack = self._stacks.get(s)
            if stack is None:
                stack = self._stacks[s] = np.zeros(self.n_stack * self.frame_dim, dtype=np.float32)
            stack[:-self.frame_dim] = stack[self.frame_dim:].copy()
            stack[-self.frame_dim:] = obs[b]
            stacked[b] = stack
        return self._forward(stacked, generators, slots)
