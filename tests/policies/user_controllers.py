"""Controllers a user might write, for the module:callable loader tests."""

import numpy as np


def steady(observations):
    return np.zeros((len(observations), 2))


class Hover:
    observation_dim = 8
    action_dim = 2

    def act(self, observations, generators=None):
        return np.tile([0.1, 0.0], (len(observations), 1))


class WrongSize:
    observation_dim = 4
    action_dim = 2

    def act(self, observations, generators=None):
        return np.zeros((len(observations), 2))


class BatchCoupled:
    """A controller whose rows depend on their batch, as torch run on a whole batch can in the
    last bits: here, openly, a throttle nudged by the batch's mean altitude."""

    observation_dim = 8
    action_dim = 2

    def act(self, observations, generators=None):
        obs = np.asarray(observations, dtype=np.float64)
        main = 0.3 - obs[:, 3] + 1e-6 * obs[:, 1].mean()
        return np.stack([main, -3.0 * obs[:, 4] - obs[:, 5]], axis=1)
