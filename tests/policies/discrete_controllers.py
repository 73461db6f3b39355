"""Discrete-action user code for the discrete tests (issue 22)."""

import numpy as np


class OutOfSpace:
    """Returns engine 5 on the lander's Discrete(4) once it is low: the controller's error."""

    observation_dim = 8
    action_dim = 1

    def act(self, observations, generators=None):
        obs = np.asarray(observations)
        return np.where(obs[:, 1] < 0.6, 5.0, 0.0)  # shape (B,), as SB3's predict returns


def integer_engines(observations):
    """A plain function returning integers: the main engine below y = 0.8, else nothing."""
    return (np.asarray(observations)[:, 1] < 0.8).astype(np.int64) * 2


def cart_push(observations):
    """Push toward where CartPole's pole is falling (Gymnasium's 0 left, 1 right)."""
    obs = np.asarray(observations)
    return (obs[:, 2] + 0.5 * obs[:, 3] > 0).astype(np.int64)


def pendulum_pd(observations):
    """A PD torque on Pendulum-v1's (cos, sin, ω) observation, within its Box(-2, 2)."""
    obs = np.asarray(observations, dtype=np.float64)
    return np.clip(-(6.0 * np.arctan2(obs[:, 1], obs[:, 0]) + 1.0 * obs[:, 2]), -2, 2)[:, None]
