"""The observation pipeline a checkpoint was trained behind, rebuilt around its policy.

SB3 and RL Zoo train a policy behind an ``env_wrapper`` (sb3-contrib's ``TimeFeatureWrapper``:
the remaining time as one more observation; RL Zoo's ``FrameSkip``: a decision every k steps), ``VecNormalize`` (observation statistics) and
``VecFrameStack`` (the last k observations side by side); the policy alone, on raw
observations, is another controller. These wrappers apply the same transformations, in
RL Zoo's order (the env wrapper inside the vectorized env, then normalize, then stack), in
numpy, row by row.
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
        #: A Dict policy's layout, as the observations reach this wrapper.
        self.observation_layout = getattr(inner, "observation_layout", None)
        self._inner_stateful = is_stateful(inner)

    def _forward(self, x: np.ndarray, generators: Any, slots: Sequence[int] | None) -> np.ndarray:
        if self._inner_stateful:
            return self.inner.act(x, generators, slots=slots)
        return self.inner.act(x, generators)


class NormalizeObservations(_Wrapper):
    """SB3 ``VecNormalize`` at evaluation time: ``clip((obs − mean) / sqrt(var + ε), −c, c)``
    (of Dict observations, on the components ``normalized`` marks: the keys in ``norm_obs_keys``)."""

    def __init__(self, inner: Any, mean: np.ndarray, var: np.ndarray, epsilon: float, clip_obs: float,
                 normalized: np.ndarray | None = None) -> None:
        super().__init__(inner, int(np.shape(mean)[0]))
        self.mean = np.asarray(mean, dtype=np.float64)
        self.scale = np.sqrt(np.asarray(var, dtype=np.float64) + float(epsilon))
        self.clip_obs = float(clip_obs)
        self.normalized = None if normalized is None or np.all(normalized) else np.asarray(normalized, dtype=bool)
        if self._inner_stateful:
            self.reset = inner.reset

    def act(self, observations: np.ndarray, generators: Any = None, slots: Sequence[int] | None = None) -> np.ndarray:
        raw = np.asarray(observations, dtype=np.float64)
        x = np.clip((raw - self.mean) / self.scale, -self.clip_obs, self.clip_obs)
        if self.normalized is not None:
            x = np.where(self.normalized, x, raw)
        # SB3 hands the policy float32 observations: round as it does.
        return self._forward(x.astype(np.float32), generators, slots)


class TimeFeature(_Wrapper):
    """sb3-contrib's ``TimeFeatureWrapper``: ``1 − t / max_steps`` (t: steps taken since the
    reset; 1.0 throughout in its ``test_mode``) in the observations' dtype, appended to the
    observation — of a Dict observation, to its ``observation`` key — as the policy was
    trained to see it. A rollout's count starts at its reset, as the wrapper's does."""

    def __init__(self, inner: Any, max_steps: int, dtype: str = "float32", test_mode: bool = False) -> None:
        layout = getattr(inner, "observation_layout", None)
        dim = getattr(inner, "observation_dim", None)
        if dim is None:
            raise ValueError("a time feature needs the policy's observation size")
        super().__init__(inner, int(dim) - 1)
        if layout is not None:
            keys = [k for k, _ in layout]
            if "observation" not in keys:
                raise ValueError("a time feature of Dict observations is appended to their 'observation' key")
            at = keys.index("observation")
            self.insert_at = sum(n for _, n in layout[:at + 1]) - 1
            self.observation_layout = tuple((k, n - 1 if k == "observation" else n) for k, n in layout)
        else:
            self.insert_at = self.observation_dim
        self.max_steps, self.test_mode, self.dtype = int(max_steps), bool(test_mode), np.dtype(dtype)
        self._steps: dict[int, int] = {}

    def reset(self, slots: Sequence[int]) -> None:
        for s in slots:
            self._steps[s] = 0
        if self._inner_stateful:
            self.inner.reset(slots)

    def act(self, observations: np.ndarray, generators: Any = None, slots: Sequence[int] | None = None) -> np.ndarray:
        obs = np.asarray(observations, dtype=np.float64)
        rows = list(slots) if slots is not None else list(range(len(obs)))
        features = np.empty(len(obs), dtype=np.float64)
        for b, s in enumerate(rows):
            t = self._steps.get(s, 0)
            features[b] = 1.0 if self.test_mode else float(self.dtype.type(1 - t / self.max_steps))
            self._steps[s] = t + 1
        x = np.insert(obs, self.insert_at, features, axis=1)
        # VecNormalize reads them in the observations' own dtype; a policy reads float32 (SB3's .float()).
        return self._forward(x if isinstance(self.inner, NormalizeObservations) else x.astype(np.float32),
                             generators, slots)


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


class ActionRepeat(_Wrapper):
    """RL Zoo's ``FrameSkip``: the policy decides every ``skip``-th step and its action is repeated
    in between (the wrapper steps its environment ``skip`` times per decision, summing the reward:
    the episode, its steps and its return are the environment's own, so only the decisions thin
    out). Everything behind it — statistics, stack, time feature — sees only the decision steps,
    as behind the env wrapper it is in RL Zoo. A rollout's count starts at its reset."""

    def __init__(self, inner: Any, skip: int) -> None:
        super().__init__(inner, int(getattr(inner, "observation_dim", 0) or 0))
        self.skip = int(skip)
        self._held: dict[int, tuple[int, Any]] = {}
        self.action_space = getattr(inner, "action_space", None)

    def reset(self, slots: Sequence[int]) -> None:
        for s in slots:
            self._held.pop(s, None)
        if self._inner_stateful:
            self.inner.reset(slots)

    def act(self, observations: np.ndarray, generators: Any = None, slots: Sequence[int] | None = None) -> np.ndarray:
        rows = list(slots) if slots is not None else list(range(len(observations)))
        deciding = [b for b, s in enumerate(rows) if self._held.get(s, (0, None))[0] % self.skip == 0]
        fresh = {}
        if deciding:
            picked = [rows[b] for b in deciding]
            gens = [generators[b] for b in deciding] if generators is not None else None
            out = self._forward(np.asarray(observations)[deciding], gens, picked if slots is not None else None)
            fresh = dict(zip(deciding, np.asarray(out)))
        actions = []
        for b, s in enumerate(rows):
            count, held = self._held.get(s, (0, None))
            action = fresh[b] if b in fresh else held
            self._held[s] = (count + 1, action)
            actions.append(action)
        return np.asarray(actions)
