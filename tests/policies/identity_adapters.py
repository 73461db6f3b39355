"""Adapters for the identity tests (issue 25, item 5)."""

import numpy as np

from clearance.domains.lunar_lander.heuristics import TunedHeuristicController

#: One declaration for the whole module (a team's file of factories, one per checkpoint).
CLEARANCE_IDENTITY = "checkpoints of 2026-12-01"


def dqn():
    return TunedHeuristicController()


def ppo():
    return TunedHeuristicController()


class Predictor:
    """An object with SB3's predict (no act), declaring its own identity."""

    clearance_identity = "predictor weights v2"

    def predict(self, observation, deterministic=True):
        return np.zeros((len(observation), 2)), None


def predictor():
    return Predictor()
