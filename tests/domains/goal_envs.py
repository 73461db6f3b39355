"""A goal-conditioned environment as Gymnasium-Robotics lays them out (registered on import).

``GoalPoint-v0``: a point mass on a plane driven by a 2-D force toward a goal drawn at reset
within ``target_range`` of the origin; ``Dict`` observations ``observation`` (position,
velocity), ``achieved_goal`` (position), ``desired_goal`` (the goal) — built in that order,
as Fetch builds its dict, while the space sorts its keys; ``info["is_success"]`` as Fetch
reports it (1.0 within ``distance_threshold``), the episode terminating there; Fetch's sparse
reward and ``compute_reward`` (what HER relabels with). Cheap enough
for the suite (no physics engine), real enough for HER's observation layout.

``pd_controller`` reaches every goal; ``still`` never moves.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

DT, MASS = 0.1, 1.0


class GoalPoint(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self) -> None:
        box = lambda n: gym.spaces.Box(-np.inf, np.inf, (n,), np.float64)  # noqa: E731
        self.observation_space = gym.spaces.Dict({"observation": box(4), "desired_goal": box(2),
                                                  "achieved_goal": box(2)})
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.target_range = 1.0
        self.distance_threshold = 0.1

    def _obs(self) -> dict:
        return {"observation": np.concatenate([self.pos, self.vel]), "achieved_goal": self.pos.copy(),
                "desired_goal": self.goal.copy()}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos, self.vel = np.zeros(2), np.zeros(2)
        self.goal = self.np_random.uniform(-self.target_range, self.target_range, 2)
        return self._obs(), {"is_success": 0.0}

    def step(self, action):
        force = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.vel = self.vel + DT * force / MASS
        self.pos = self.pos + DT * self.vel
        success = float(np.linalg.norm(self.pos - self.goal) < self.distance_threshold)
        reward = float(self.compute_reward(self.pos, self.goal, {}))
        return self._obs(), reward, bool(success), False, {"is_success": success}

    def compute_reward(self, achieved_goal, desired_goal, info):
        """Fetch's sparse reward (−1 until within the threshold, then 0), vectorized as HER calls it."""
        distance = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return -(distance >= self.distance_threshold).astype(np.float64)


gym.register("GoalPoint-v0", entry_point=GoalPoint, max_episode_steps=80)

#: The flattened layout (the space's sorted keys): achieved_goal 0:2, desired_goal 2:4, observation 4:8.
PD_GAIN, PD_DAMPING = 2.0, 2.0


def pd_controller(obs: np.ndarray) -> np.ndarray:
    """Force toward the goal, damped: reaches any goal within the range in well under 80 steps."""
    obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    return np.clip(PD_GAIN * (obs[:, 2:4] - obs[:, 0:2]) - PD_DAMPING * obs[:, 6:8], -1.0, 1.0)


def still(obs: np.ndarray) -> np.ndarray:
    """Never moves: reaches no goal."""
    return np.zeros((len(np.atleast_2d(obs)), 2))


class GoalPixels(gym.Env):
    """A pixel task small enough to train a CNN here: a 9 × 9 grid drawn as a 36 × 36 grey image
    (the goal's cell at 128, the agent's at 255), five moves (stay, up, down, left, right), the goal
    reached when the agent stands on it (``info["is_success"]``, the episode ends), −0.05 a step."""

    metadata = {"render_modes": []}
    GRID, CELL = 9, 4

    def __init__(self) -> None:
        side = self.GRID * self.CELL
        self.observation_space = gym.spaces.Box(0, 255, (side, side, 1), np.uint8)
        self.action_space = gym.spaces.Discrete(5)

    def _obs(self) -> np.ndarray:
        image = np.zeros(self.observation_space.shape, np.uint8)
        for (r, c), value in ((self.goal, 128), (self.agent, 255)):
            image[r * self.CELL:(r + 1) * self.CELL, c * self.CELL:(c + 1) * self.CELL, 0] = value
        return image

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        cells = self.np_random.choice(self.GRID * self.GRID, size=2, replace=False)
        self.agent, self.goal = [divmod(int(c), self.GRID) for c in cells]
        return self._obs(), {"is_success": 0.0}

    def step(self, action):
        dr, dc = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))[int(action)]
        self.agent = (min(max(self.agent[0] + dr, 0), self.GRID - 1), min(max(self.agent[1] + dc, 0), self.GRID - 1))
        success = float(self.agent == self.goal)
        return self._obs(), (1.0 if success else -0.05), bool(success), False, {"is_success": success}


gym.register("GoalPixels-v0", entry_point=GoalPixels, max_episode_steps=40)
