"""Env wrappers as users write them, for ``--trust-model-code`` (imported in the controller process)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class RemainingTime(gym.Wrapper):
    """sb3-contrib's TimeFeatureWrapper, written out: 1 − t/max_steps appended (Box observations)."""

    def __init__(self, env: gym.Env, max_steps: int = 200) -> None:
        super().__init__(env)
        self.max_steps, self.t = max_steps, 0

    def reset(self, **kwargs):
        self.t = 0
        obs, info = self.env.reset(**kwargs)
        return self._obs(obs), info

    def step(self, action):
        self.t += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._obs(obs), reward, terminated, truncated, info

    def _obs(self, obs):
        return np.append(obs, np.float32(1 - self.t / self.max_steps))


class SkipFrames(gym.Wrapper):
    """Repeats each action twice (RL Zoo's FrameSkip): it steps its environment twice per step."""

    def step(self, action):
        self.env.step(action)
        return self.env.step(action)


class DoubleAction(gym.Wrapper):
    """Changes the action it passes on."""

    def step(self, action):
        return self.env.step(np.asarray(action) * 2.0)
