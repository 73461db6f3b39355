"""A recurrent policy (sb3-contrib's RecurrentPPO, MlpLstmPolicy) evaluated in numpy.

The LSTM state is per rollout: the engine's slot keys it (``reset(slots)`` zeroes it, as
RecurrentPPO does at an episode start), so the state follows the rollout, not the batch
row. Each row is computed in ``policies/arithmetic.py``'s arithmetic like :class:`MLPPolicy`,
so a rollout's evidence depends on neither its batch nor the machine.

PyTorch's LSTM cell (gates in the order i, f, g, o)::

    i, f, g, o = split(W_ih x + b_ih + W_hh h + b_hh)
    c' = σ(f) c + σ(i) tanh(g),   h' = σ(o) tanh(c')
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from clearance.errors import ControllerLoadError, expected
from clearance.policies import arithmetic
from clearance.policies.mlp import MLPPolicy


class LSTMPolicy:
    """Stacked LSTM layers, then an MLP head (an :class:`MLPPolicy` over the last hidden state)."""

    def __init__(self, lstm_layers: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                 head: MLPPolicy, name: str = "lstm", source: dict[str, Any] | None = None) -> None:
        if not lstm_layers:
            raise ControllerLoadError(expected("an LSTM with at least one layer", 0))
        self._layers = []
        for k, (w_ih, w_hh, b_ih, b_hh) in enumerate(lstm_layers):
            hidden = w_hh.shape[1]
            if w_ih.shape[0] != 4 * hidden or w_hh.shape != (4 * hidden, hidden):
                raise ControllerLoadError(expected(f"LSTM layer {k} weights (4H, in) and (4H, H)",
                                                   (w_ih.shape, w_hh.shape)))
            self._layers.append((arithmetic.Weights(w_ih.T), arithmetic.Weights(w_hh.T),
                                 (b_ih + b_hh).astype(np.float64), hidden))
        self.hidden = self._layers[-1][3]
        if head.observation_dim != self.hidden:
            raise ControllerLoadError(expected(f"a head taking the LSTM's {self.hidden} features", head.observation_dim))
        self.head = head
        self.observation_dim = lstm_layers[0][0].shape[1]
        self.action_dim = head.action_dim
        self.name = name
        self.source = source or {}
        self._state: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        self.set_forward(head.forward)

    def set_forward(self, forward: str) -> None:
        self.head.set_forward(forward)
        self.forward = forward
        legacy = forward == arithmetic.LEGACY
        self._sigmoid = (lambda x: 1.0 / (1.0 + np.exp(-x))) if legacy else arithmetic.sigmoid
        self._tanh = np.tanh if legacy else arithmetic.tanh

    def _zero(self) -> list[tuple[np.ndarray, np.ndarray]]:
        return [(np.zeros(h), np.zeros(h)) for *_, h in self._layers]

    def reset(self, slots: Sequence[int]) -> None:
        for s in slots:
            self._state[s] = self._zero()

    def act(self, observations: np.ndarray, generators: Any = None, slots: Sequence[int] | None = None) -> np.ndarray:
        x = np.asarray(observations, dtype=np.float64)
        rows = list(slots) if slots is not None else list(range(len(x)))
        states = [self._state.get(s) or self._zero() for s in rows]
        for k, (w_ih, w_hh, b, hidden) in enumerate(self._layers):
            h = np.stack([st[k][0] for st in states])
            c = np.stack([st[k][1] for st in states])
            gates = arithmetic.matmul(x, w_ih, self.forward) + arithmetic.matmul(h, w_hh, self.forward) + b
            i, f, g, o = (gates[:, j * hidden:(j + 1) * hidden] for j in range(4))
            c = self._sigmoid(f) * c + self._sigmoid(i) * self._tanh(g)
            h = self._sigmoid(o) * self._tanh(c)
            for b_row, st in enumerate(states):
                st[k] = (h[b_row], c[b_row])
            x = h
        for s, st in zip(rows, states):
            self._state[s] = st
        return self.head.act(x)
