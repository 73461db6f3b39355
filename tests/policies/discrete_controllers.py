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
