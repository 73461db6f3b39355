"""Gymnasium environments that break the step() protocol, registered on import
(``--domain gym:tests.domains.lying_envs:ID``): their lies are the domain's error, not a rollout."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class _Lying(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = gym.spaces.Discrete(2)
    lie = "none"

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        obs, reward, terminated = np.zeros(2, np.float32), 1.0, self.t >= 5
        if self.lie == "terminated" and self.t >= 3:
            return obs, reward, np.array([True, False]), False, {}
        if self.lie == "observation" and self.t >= 3:
            return np.array(["a", "b"]), reward, terminated, False, {}
        if self.lie == "reward":
            return obs, "1.0", terminated, False, {}
        return obs, reward, terminated, False, {}


def _kind(lie):
    return type(f"Lying{lie.title()}", (_Lying,), {"lie": lie})


for _lie in ("terminated", "observation", "reward", "none"):
    gym.register(f"Lying{_lie.title()}-v0", entry_point=_kind(_lie), max_episode_steps=10)
