"""An RL Zoo ``env_wrapper`` clearance does not implement, imported and run (``--trust-model-code``).

The wrapper is the user's class, built as RL Zoo builds it (``Wrapper(env, **kwargs)``),
around a stand-in environment that hands it the domain's observations: a rollout's first
call is the wrapper's ``reset()`` (the stand-in returns the observation the domain gave),
every later one its ``step(action)`` with the action the policy took (the stand-in returns
the next observation). What the wrapper returns is what the policy sees. Only wrappers that
transform observations can be run this way: one that changes the action it passes on, steps
its environment more than once per step (frame skipping) or ends episodes itself would act
on an environment the domain does not have, and is refused when it does so. It runs in the
controller process, with the rest of the user's code.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from clearance.domains.observations import flatten_dict
from clearance.errors import ControllerLoadError, expected
from clearance.policies.base import is_stateful


class _StandIn(gym.Env):
    """The environment an imported wrapper wraps: the domain's spaces, its observations."""

    def __init__(self, observation_space: Any, action_space: Any, layout: Any) -> None:
        self.observation_space, self.action_space = observation_space, action_space
        self.layout, self.steps = layout, 0
        self.pending: np.ndarray | None = None
        self.action: np.ndarray | None = None

    def _give(self) -> Any:
        obs, self.pending = self.pending, None
        if obs is None:
            raise ControllerLoadError(expected("a wrapper that steps its environment once per step", "a second call"))
        if self.layout is None:
            return obs
        out, at = {}, 0
        for key, size in self.layout:
            out[key], at = obs[at:at + size], at + size
        return out

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        return self._give(), {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self.action is not None and not np.array_equal(np.asarray(action).reshape(-1), self.action.reshape(-1)):
            raise ControllerLoadError(expected("a wrapper that passes the policy's action on unchanged",
                                               f"{np.asarray(action).tolist()} for {self.action.tolist()}"))
        self.steps += 1
        return self._give(), 0.0, False, False, {}


class ImportedEnvWrapper:
    """The controller protocol around ``inner`` behind an imported env wrapper, one per slot."""

    def __init__(self, name: str, kwargs: dict[str, Any], inner: Any, domain: Any) -> None:
        module, _, cls = name.rpartition(".")
        try:
            self._cls = getattr(importlib.import_module(module), cls)
        except (ImportError, AttributeError, ValueError) as exc:
            raise ControllerLoadError(expected(f"the env_wrapper {name} importable (--trust-model-code)",
                                               f"{exc.__class__.__name__}: {exc}"[:200])) from None
        self.name, self.kwargs, self.inner, self.domain = name, kwargs, inner, domain
        self._inner_stateful = is_stateful(inner)
        self.action_dim = getattr(inner, "action_dim", None)
        self.observation_dim = getattr(domain, "observation_dim", None)
        self.observation_layout = getattr(domain, "observation_layout", None)
        self._slots: dict[int, tuple[_StandIn, Any, bool]] = {}

    def _spaces(self) -> tuple[Any, Any]:
        from gymnasium import spaces

        def box(n: int) -> Any:
            return spaces.Box(-np.inf, np.inf, (n,), dtype=np.float32)
        layout = self.observation_layout
        obs = spaces.Dict({k: box(n) for k, n in layout}) if layout else box(int(self.observation_dim or 0))
        space: Any = getattr(self.domain, "action_space", None)
        act = spaces.Discrete(space.n) if getattr(space, "kind", "") == "discrete" else \
            spaces.Box(-np.inf, np.inf, (int(self.domain.action_dim),), dtype=np.float32)
        return obs, act

    def reset(self, slots: Sequence[int]) -> None:
        for s in slots:
            stand_in = _StandIn(*self._spaces(), self.observation_layout)
            try:
                wrapper = self._cls(stand_in, **self.kwargs)
            except Exception as exc:  # noqa: BLE001 - the user's wrapper raises anything
                raise ControllerLoadError(expected(f"{self.name}(env, **kwargs) from config.yml to build",
                                                   f"{exc.__class__.__name__}: {exc}"[:200])) from None
            self._slots[s] = (stand_in, wrapper, True)
        if self._inner_stateful:
            self.inner.reset(slots)

    def act(self, observations: np.ndarray, generators: Any = None, slots: Sequence[int] | None = None) -> np.ndarray:
        rows = list(slots) if slots is not None else list(range(len(observations)))
        seen = []
        for b, s in enumerate(rows):
            if s not in self._slots:
                self.reset([s])
            stand_in, wrapper, first = self._slots[s]
            stand_in.pending = np.asarray(observations[b])
            obs = wrapper.reset()[0] if first else wrapper.step(stand_in.action)[0]
            self._slots[s] = (stand_in, wrapper, False)
            layout = getattr(self.inner, "observation_layout", None)
            seen.append(flatten_dict(obs, layout) if layout else np.asarray(obs, dtype=np.float64).reshape(-1))
        x = np.asarray(seen, dtype=np.float32)
        actions = self.inner.act(x, generators, slots=slots) if self._inner_stateful else self.inner.act(x, generators)
        for b, s in enumerate(rows):
            self._slots[s][0].action = np.asarray(actions[b])
        return actions
