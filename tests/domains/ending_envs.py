"""Two endings Gymnasium's signals alone cannot tell apart, as BipedalWalker has them: both
terminate; a fall's last reward is −100, a finish's an ordinary one (registered on import)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class _Walker(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    last = 0.3

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(4, np.float32), {}

    def step(self, action):
        self.t += 1
        done = self.t >= 20
        return np.zeros(4, np.float32), (self.last if done else 0.1), done, False, {}


gym.register("FinishingWalker-v0", entry_point=type("Finishing", (_Walker,), {"last": 0.3}), max_episode_steps=100)
gym.register("FallingWalker-v0", entry_point=type("Falling", (_Walker,), {"last": -100.0}), max_episode_steps=100)
