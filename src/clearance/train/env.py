"""A Gymnasium environment over the project's own testbed, for training.

Training sees the same kind of operating conditions as validation: each episode draws ζ
from the campaign's distribution and runs on the domain's simulator (gains, wind,
noise, initial state). Its random stream is ``SeedSequence(seed, spawn_key=
(TRAINING_STREAM, rank, resume_step))``: a branch of the seed tree that no validation
rollout (spawn key (i,), i < 2**31) can reach.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np

from clearance.conditions import ConditionDistribution
from clearance.domains.base import end_reasons_of
from clearance.rollout.seeds import TRAINING_STREAM
from clearance.safety import SafetySpec
from clearance.train.objectives import SpecShaping


class TestbedEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, domain: Any, conditions: ConditionDistribution, spec: SafetySpec, seed: int, rank: int,
                 resume_step: int = 0, shaping: SpecShaping | None = None) -> None:
        super().__init__()
        self.sim = domain.make_simulator()
        #: The end reasons that are the time limit's, not the task's (Gymnasium's truncation).
        self._truncations = {k for k, r in (end_reasons_of(domain) or {}).items() if r.truncated}
        base = self.sim.env
        self.observation_space = base.observation_space
        self.action_space = base.action_space
        self.conditions = conditions
        self.safety_spec = spec  # not ``spec``: gymnasium.Env.spec is the EnvSpec
        self._rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(TRAINING_STREAM, rank, resume_step)))
        self._t0 = time.perf_counter()
        self.shaping = shaping

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        zeta = self.conditions.sample(self._rng)
        env_seed = int(self._rng.integers(0, 2**32))
        noise_rng = np.random.default_rng(self._rng.integers(0, 2**63))
        obs = self.sim.start(zeta, env_seed, noise_rng)
        if self.shaping is not None:
            self.shaping.reset(self.sim)
        self._t0 = time.perf_counter()
        return np.asarray(obs, dtype=np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        before = self.sim.reward
        obs, done = self.sim.step(np.asarray(action, dtype=np.float64))
        reward = self.sim.reward - before
        if self.shaping is not None:
            reward += self.shaping.step(self.sim, done)
        info: dict[str, Any] = {}
        terminated = truncated = False
        if done:
            truncated = self.sim.end_reason in self._truncations
            terminated = not truncated
            out = self.sim.outcome()
            _, safe = self.safety_spec.evaluate(out.record)
            # The keys SB3's Monitor would add, so ep_info_buffer fills without a wrapper.
            info["episode"] = {"r": out.reward, "l": out.length, "t": time.perf_counter() - self._t0}
            info["safe"] = bool(safe)
            info["end_reason"] = out.end_reason
        return np.asarray(obs, dtype=np.float32), float(reward), terminated, truncated, info
