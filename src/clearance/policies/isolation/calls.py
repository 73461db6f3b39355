"""One batched controller call, with faults attributed to the rows that caused them.

The engine calls it in the worker for controllers that are our own code, and the controller
process (``process.py``) calls it for user code: the same rule in both
places, so a row's actions do not depend on where its controller ran.
"""

from __future__ import annotations

import traceback
from typing import Any

import numpy as np


def describe_exception(exc: BaseException) -> str:
    frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    where = f" at {frame.filename.rsplit('/', 1)[-1]}:{frame.lineno}" if frame else ""
    return f"{exc.__class__.__name__}: {exc}{where}"[:500]


def call_batch(controller: Any, obs: np.ndarray, gens: list, act_dim: int,
               ids: list[int] | None = None) -> tuple[np.ndarray, dict[int, str]]:
    """One batched controller call; on failure, find the offending rows one by one.

    ``ids`` (stateful controllers only) are the rows' slots, passed as ``slots=``.
    """
    failures: dict[int, str] = {}

    def call(rows: slice) -> Any:
        if ids is None:
            return controller.act(obs[rows], gens[rows])
        return controller.act(obs[rows], gens[rows], slots=ids[rows])

    try:
        actions = _rows(np.asarray(call(slice(None)), dtype=np.float64), act_dim)
        if actions.shape == (len(obs), act_dim) and np.all(np.isfinite(actions)):
            return actions, failures
    except Exception:
        pass
    # Slow path, only on a fault: call row by row to attribute it to the right rollouts. (A
    # stochastic controller draws again for the healthy rows here, so their outcomes depend on
    # the faulty batch-mate, and a stateful one advances twice: acceptable, since the campaign's
    # evidence already holds an error.)
    actions = np.zeros((len(obs), act_dim))
    for j in range(len(obs)):
        try:
            a = _rows(np.asarray(call(slice(j, j + 1)), dtype=np.float64), act_dim)
        except Exception as exc:
            failures[j] = "controller raised " + describe_exception(exc)
            continue
        if a.shape != (1, act_dim):
            failures[j] = f"controller returned actions of shape {a.shape[1:] if a.ndim else a.shape}, expected ({act_dim},)"
        elif not np.all(np.isfinite(a)):
            failures[j] = f"controller returned a non-finite action {a[0].tolist()}"
        else:
            actions[j] = a[0]
    return actions, failures


def _rows(actions: np.ndarray, act_dim: int) -> np.ndarray:
    """A batch of one-number actions may come as shape (B,) (SB3's predict for Discrete)."""
    return actions[:, None] if act_dim == 1 and actions.ndim == 1 else actions


def check_space(n_choices: int, actions: np.ndarray, failures: dict[int, str]) -> None:
    """Rows whose action is not one of 0 … n − 1 (a ``Discrete(n)`` space) fail, with the value:
    the controller's error, never rounded or clipped into a valid action."""
    a = actions[:, 0]
    bad = ~((a == np.floor(a)) & (a >= 0) & (a < n_choices))
    for j in np.flatnonzero(bad):
        failures.setdefault(int(j), f"controller returned action {float(a[j])!r} outside Discrete({n_choices})")
