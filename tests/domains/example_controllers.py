"""Controllers that solve (and do not solve) the tasks of the shipped example specs: a spec is
judged against both (tests/domains/test_example_specs.py)."""

from __future__ import annotations

import numpy as np


def pendulum_swing_up(observations):
    """Energy pumping to the top (the pendulum's energy E is 0 upright and at rest, below 0 below
    it), then a PD law holding it there. Pendulum-v1: θ̈ = 15 sin θ + 3u, |u| ≤ 2."""
    obs = np.asarray(observations, dtype=np.float64)
    cos, sin, w = obs[:, 0], obs[:, 1], obs[:, 2]
    theta = np.arctan2(sin, cos)
    energy = w**2 / 6.0 + 5.0 * (cos - 1.0)
    pump = np.where(w >= 0, 2.0, -2.0) * (energy < 0)
    hold = -(12.0 * theta + 2.5 * w)
    u = np.where(cos > 0.8, hold, pump)
    return np.clip(u, -2.0, 2.0).reshape(-1, 1)


def no_torque(observations):
    return np.zeros((len(observations), 1))


def push_with_the_velocity(observations):
    """MountainCar: push the way the car moves (from rest, to the left): it swings up and out."""
    v = np.asarray(observations)[:, 1]
    return np.where(v >= 0, 1.0, -1.0).reshape(-1, 1)


def balance_the_pole(observations):
    """CartPole: push the way the pole falls, and back to the centre (a PD law on angle and position;
    action 1 pushes right)."""
    s = np.asarray(observations, dtype=np.float64)
    return (10.0 * s[:, 2] + 1.5 * s[:, 3] + 0.3 * s[:, 0] + 0.6 * s[:, 1] > 0).astype(np.float64).reshape(-1, 1)
