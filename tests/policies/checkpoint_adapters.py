"""Controllers as users write them around real checkpoints (module:callable adapters)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "checkpoints"
ZOO_RUN = FIXTURES / "rl-zoo" / "ppo" / "LunarLanderContinuous-v3_1"
ENV = "LunarLanderContinuous-v3"


class _Spaces:
    """An env with the lander's spaces: VecNormalize.load wants a VecEnv to wrap."""

    def __init__(self) -> None:
        import gymnasium as gym

        class Env(gym.Env):
            observation_space = gym.spaces.Box(-np.inf, np.inf, (8,), np.float32)
            action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

            def reset(self, *, seed=None, options=None):
                return np.zeros(8, np.float32), {}

            def step(self, action):
                return np.zeros(8, np.float32), 0.0, True, False, {}

        self.env = Env


class SB3Pipeline:
    """SB3's own loader and VecNormalize, exactly as a Zoo user evaluates the run folder."""

    clearance_identity = [str(ZOO_RUN / f"{ENV}.zip"), str(ZOO_RUN / ENV / "vecnormalize.pkl")]

    def __init__(self) -> None:
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        self.model = PPO.load(ZOO_RUN / f"{ENV}.zip", device="cpu")
        self.norm = VecNormalize.load(str(ZOO_RUN / ENV / "vecnormalize.pkl"), DummyVecEnv([_Spaces().env]))
        self.norm.training = False

    def act(self, observations, generators=None):
        actions, _ = self.model.predict(self.norm.normalize_obs(np.asarray(observations)), deterministic=True)
        return actions


def sb3_model():
    """A factory returning an SB3 model: an object with predict() only."""
    from stable_baselines3 import PPO

    return PPO.load(FIXTURES / "ppo-tanh.zip", device="cpu")


class AlwaysRaises:
    def act(self, observations, generators=None):
        raise RuntimeError("model not on this device")


MODEL_FILE = os.environ.get("CLEARANCE_TEST_MODEL_FILE", str(FIXTURES / "lander.onnx"))
CLEARANCE_IDENTITY = [MODEL_FILE]


class OnnxAdapter:
    """A team's own ONNX adapter that declares the file it reads (module CLEARANCE_IDENTITY)."""

    def __init__(self) -> None:
        from clearance.policies.onnx import OnnxController

        self.inner = OnnxController(MODEL_FILE)

    def act(self, observations, generators=None):
        return self.inner.act(observations)
