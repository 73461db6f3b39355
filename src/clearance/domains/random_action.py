"""``random``: the built-in of every domain with a Gymnasium action space — a uniformly random
action each step, from the rollout's own generator (never a global one)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clearance.domains.base import ActionSpace


class RandomAction:
    """A uniform action of ``space`` per row: one of its ``n`` choices, or each component of a
    ``Box`` uniform between ``low`` and ``high``."""

    name = "random"
    #: The built-in's declared identity (``policies/builtin_identity.py``): raise the version if a draw changes.
    LAW, LAW_VERSION = "random-action", 1

    def __init__(self, space: ActionSpace, low: np.ndarray | None = None, high: np.ndarray | None = None) -> None:
        self.space = self.action_space = space
        self.low = np.zeros(1) if low is None else low
        self.high = np.zeros(1) if high is None else high
        self.action_dim = space.width

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None) -> np.ndarray:
        if generators is None:
            raise ValueError("the random controller needs one generator per observation row")
        if self.space.kind == "discrete":
            return np.array([[float(g.integers(0, self.space.n))] for g in generators]).reshape(-1, 1)
        return np.array([g.uniform(self.low, self.high) for g in generators]).reshape(-1, self.space.width)
