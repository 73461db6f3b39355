"""The Controller protocol: anything that maps a batch of observations to actions.

In the spirit of Stable-Baselines3's evaluator, which accepts "anything with predict",
a controller needs only ``act(observations, generators) -> actions`` with shapes
(B, observation_dim) → (B, action_dim). A stochastic controller draws only from
``generators[b]``, the rollout's own seeded stream, so a rollout's outcome does not depend
on which other rollouts share its batch.

A *stateful* controller (a recurrent policy, a frame stack, a PID with an integrator)
also has ``reset(slots)``. The engine runs each rollout in a *slot* that it keeps for the
rollout's whole life; it calls ``reset([slot])`` when a rollout starts there, and passes
``act(observations, generators, slots=...)`` the slot of every row. Rows are reordered
between steps as rollouts end; slots are not. State kept per slot therefore follows the
rollout, and (if each row is computed on its own) a rollout's evidence is the same
whatever shares its batch.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol, get_args, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from clearance.policies.isolation import ControllerRef


@runtime_checkable
class Controller(Protocol):
    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None) -> np.ndarray:
        """Actions for a batch of observations, shape (B, action_dim)."""


@runtime_checkable
class StatefulController(Protocol):
    def reset(self, slots: Sequence[int]) -> None:
        """Rollouts start in ``slots``: forget what those slots remembered."""

    def act(self, observations: np.ndarray, generators: Sequence[np.random.Generator] | None = None,
            slots: Sequence[int] | None = None) -> np.ndarray:
        """Actions for a batch of observations; row b belongs to the rollout in ``slots[b]``."""


def is_stateful(controller: object) -> bool:
    """Whether ``controller`` keeps per-rollout state (it has ``reset(slots)``)."""
    return callable(getattr(controller, "reset", None))


#: How a controller was loaded, as its campaign records it: a built-in, an exported numpy policy, an SB3
#: checkpoint (a zip or an RL Zoo run), an ONNX model, a ``module:callable``; handed to the Python API,
#: an SB3 model in memory or any other object.
ControllerKind = Literal["builtin", "exported", "sb3", "onnx", "module", "sb3-memory", "object"]
CONTROLLER_KINDS: tuple[str, ...] = get_args(ControllerKind)


@dataclass
class LoadedController:
    """A controller with its identity, as stored with every campaign."""

    #: The controller, or (user code) a ``ControllerRef`` each worker loads itself.
    controller: Controller | ControllerRef
    name: str
    sha256: str
    #: Where it comes from, as ``--controller`` names it: a built-in name, an export folder,
    #: ``sb3:ZIP``, ``onnx:FILE``, ``module:attr`` ("spec" in this code means a safety spec only).
    source: str
    kind: ControllerKind
    #: How it was loaded, beyond the spec (``vecnormalize`` file, ``frame_stack``, ``identity``…).
    options: dict[str, str] = field(default_factory=dict)
    #: What a probed controller (a ``ControllerRef``) declared in its probe: (observation size,
    #: action size, action space as JSON). None for a controller loaded here, which declares
    #: them itself.
    declared: tuple[int | None, int | None, dict[str, Any] | None] | None = field(default=None, repr=False)
    #: A built-in's digests from before built-ins declared their identities
    #: (``policies/recorded_identities.py``): a ledger holding one of them ran this controller.
    recorded_as: tuple[str, ...] = field(default=(), repr=False)

    def is_recorded(self, digest: object) -> bool:
        """Whether a ledger's controller digest names this controller."""
        return digest == self.sha256 or digest in self.recorded_as

    def describe(self) -> dict[str, str]:
        # The ledger's controller_json keeps the key "spec" (schema 1–3 ledgers all hold it).
        return {"name": self.name, "sha256": self.sha256, "spec": self.source, "kind": self.kind, **self.options}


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


def declared_space(controller: Any) -> dict[str, Any] | None:
    """The action space a controller declares itself (``action_space``), as JSON; None if it
    declares only a size (a plain ``module:callable``: its actions are checked as they come)."""
    from clearance.domains.base import action_space_of

    if getattr(controller, "action_space", None) is None and getattr(controller, "model", None) is None:
        return None
    space = action_space_of(controller) or action_space_of(getattr(controller, "model", None))
    return space.as_json() if space is not None else None
