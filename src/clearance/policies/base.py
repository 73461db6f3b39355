"""The Controller protocol: anything that maps a batch of observations to actions.

In the spirit of Stable-Baselines3's evaluator, which accepts "anything with predict",
a controller needs only ``act(observations, generators) -> actions`` with shapes
(B, observation_dim) → (B, action_dim). Controllers are memoryless; a stochastic one
draws only from ``generators[b]``, the rollout's own seeded stream, so a rollout's
outcome does not depend on which other rollouts share its batch.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Controller(Protocol):
    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None) -> np.ndarray:
        """Actions for a batch of observations, shape (B, action_dim)."""


@dataclass
class LoadedController:
    """A controller with its identity, as stored with every campaign."""

    controller: Controller
    name: str
    sha256: str
    spec: str
    kind: str  # builtin | exported | sb3 | module

    def describe(self) -> dict[str, str]:
        return {"name": self.name, "sha256": self.sha256, "spec": self.spec, "kind": self.kind}


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def sha256_files(paths: Sequence[str | Path]) -> str:
    """One digest over several files (names and contents, in the given order)."""
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).name.encode())
        h.update(bytes.fromhex(sha256_file(p)))
    return h.hexdigest()


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()

