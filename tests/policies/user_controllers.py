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
