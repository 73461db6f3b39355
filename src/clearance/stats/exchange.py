"""Improving a deterministic boundary test one state at a time (the optimal test's last step).

The Lagrangian minimisers of ``optimal.py`` are the extreme points of the set of
achievable (P(approve | p0), P(approve | p1), E[N]); the best *deterministic* test that
meets the two constraints exactly usually lies between them, a few states away from the
nearest one. Moving one boundary by one — a(n) ± 1 or r(n) ± 1, which changes the
decision in one state (n, F) — changes each root quantity by

    Δ = P(reach (n, F) | p_j) × (new outcome − old outcome at (n, F)),

where the outcome of continuing is the state's continuation value under the current
test. A forward pass (the probability of reaching each state) and a backward pass (each
state's continuation values) give Δ for every move at once. The search applies the best
single move that keeps both constraints, or else the best pair (a move that gains and one
that repairs the constraint it breaks), each checked exactly by recomputing both passes,
until no move or pair improves the objective: a local optimum of the deterministic
problem, never worse than where it started.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Moves of one boundary at one n: which boundary, and the direction.
_MOVES = ("approve+", "approve-", "reject-", "reject+")
#: Gain moves considered for pairing, per round.
_PAIR_GAINS = 40
#: Predicted pairs checked exactly per round before giving up.
_PAIR_CHECKS = 6
#: Constraints are kept with this margin inside the search, so rounding in the two passes
#: cannot carry a test over the edge (the forward programme has the last word anyway).
_MARGIN = 1e-12


@dataclass
class _Table:
    """Boundaries indexed by n = 0 … N (n = 0 decides nothing) and the two passes over them."""

    approve: np.ndarray
    reject: np.ndarray
    p: np.ndarray  # (p0, p1)

    def passes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """reach, continue-approve and continue-rollouts values, each of shape (2, N + 1, N + 2)."""
        big_n = self.approve.size - 1
        p = self.p[:, None]
        f = np.arange(big_n + 2)
        reach = np.zeros((2, big_n + 1, big_n + 2))
        reach[:, 0, 0] = 1.0
        for n in range(big_n):
            fn = f[: n + 1]
            cont = reach[:, n, : n + 1] * ((fn > self.approve[n]) & (fn < self.reject[n]))
            reach[:, n + 1, : n + 1] = p * cont
            reach[:, n + 1, 1 : n + 2] += (1.0 - p) * cont
        cont_a = np.zeros_like(reach)
        cont_e = np.zeros_like(reach)
        a_next = e_next = np.zeros((2, big_n + 2))  # unused at the horizon (nothing continues)
        for n in range(big_n, -1, -1):
            if n < big_n:
                cont_a[:, n, : n + 1] = p * a_next[:, : n + 1] + (1.0 - p) * a_next[:, 1 : n + 2]
                cont_e[:, n, : n + 1] = 1.0 + p * e_next[:, : n + 1] + (1.0 - p) * e_next[:, 1 : n + 2]
            fn = f[: n + 1]
            approving = fn <= self.approve[n]
            stopping = approving | (fn >= self.reject[n])
            a_next = np.where(approving, 1.0, np.where(stopping, 0.0, cont_a[:, n, : n + 1]))
            e_next = np.where(stopping, 0.0, cont_e[:, n, : n + 1])
            if n == 0:
                self.root = (a_next[:, 0].copy(), e_next[:, 0].copy())
        return reach, cont_a, cont_e


def _move_effects(table: _Table, reach: np.ndarray, cont_a: np.ndarray, cont_e: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every (move, n): valid, ΔP(approve | p_j) and ΔE[N | p_j] (shapes (4, N+1) and (2, 4, N+1))."""
    big_n = table.approve.size - 1
    n = np.arange(big_n + 1)
    a, r = table.approve, table.reject
    inner = (n >= 1) & (n < big_n)
    # The state each move changes, its old and new decision (1 approve, 0 continue, −1 reject).
    states = np.stack([a + 1, a, r - 1, r])
    valid = np.stack([inner & (a + 1 < r), inner & (a >= 0), inner & (r - 1 > a), inner & (r <= n)])
    at_horizon = n == big_n  # at N the split between approve and reject moves as one
    valid[0] |= at_horizon & (a + 1 <= big_n)
    valid[1] |= at_horizon & (a >= 0)
    states = np.clip(states, 0, big_n + 1)
    hit = reach[:, n[None, :], states]
    ca, ce = cont_a[:, n[None, :], states], cont_e[:, n[None, :], states]
    d_approve = np.stack([hit[:, 0] * (1.0 - ca[:, 0]), hit[:, 1] * (ca[:, 1] - 1.0),
                          -hit[:, 2] * ca[:, 2], hit[:, 3] * ca[:, 3]], axis=1)
    d_rollouts = np.stack([-hit[:, 0] * ce[:, 0], hit[:, 1] * ce[:, 1], -hit[:, 2] * ce[:, 2],
                           hit[:, 3] * ce[:, 3]], axis=1)
    # At the horizon a state moves between approve (1) and reject (0): rollouts do not change.
    d_approve[:, 0, big_n] = hit[:, 0, big_n]
    d_approve[:, 1, big_n] = -hit[:, 1, big_n]
    d_rollouts[:, :, big_n] = 0.0
    return valid, d_approve, d_rollouts


def _apply(table: _Table, moves: list[tuple[int, int]]) -> _Table:
    approve, reject = table.approve.copy(), table.reject.copy()
    big_n = approve.size - 1
    for kind, n in moves:
        if kind == 0:
            approve[n] += 1
        elif kind == 1:
            approve[n] -= 1
        elif kind == 2:
            reject[n] -= 1
        else:
            reject[n] += 1
        if n == big_n:
            reject[n] = approve[n] + 1
    return _Table(approve, reject, table.p)


def improve(approve_max: np.ndarray, reject_min: np.ndarray, p0: float, p1: float, alpha: float, power: float,
            cost: tuple[float, float], max_rounds: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """A locally optimal table from a feasible one (a(n), r(n) for n = 1 … N; see the module).

    ``cost`` = (c0, c1): the objective is c0 E[N | p0] + c1 E[N | p1]. Returns the improved
    boundaries (the same arrays' values when no move improves)."""
    table = _Table(np.concatenate([[-1], approve_max]), np.concatenate([[1], reject_min]), np.array([p0, p1]))
    weights = np.array(cost)
    state = table.passes()
    for _ in range(max_rounds):
        (far, pw), rollouts = table.root
        objective = float(weights @ rollouts)
        valid, d_a, d_e = _move_effects(table, *state)
        gain = np.where(valid, np.tensordot(weights, d_e, axes=1), np.inf)
        slack0, slack1 = alpha - _MARGIN - far, pw - power - _MARGIN
        candidates = _singles(gain, d_a, slack0, slack1) or _pairs(gain, d_a, slack0, slack1)
        for moves in candidates:
            trial = _apply(table, moves)
            trial_state = trial.passes()
            (t_far, t_pw), t_rollouts = trial.root
            if t_far <= alpha - _MARGIN and t_pw >= power + _MARGIN and weights @ t_rollouts < objective - 1e-12:
                table, state = trial, trial_state
                break
        else:
            break
    return table.approve[1:], table.reject[1:]


def _singles(gain: np.ndarray, d_a: np.ndarray, slack0: float, slack1: float) -> list[list[tuple[int, int]]]:
    ok = (gain < 0) & (d_a[0] <= slack0) & (d_a[1] >= -slack1)
    if not ok.any():
        return []
    order = np.argsort(np.where(ok, gain, np.inf), axis=None)[:_PAIR_CHECKS]
    return [[_index(i, gain.shape)] for i in order if ok.flat[i]]


def _pairs(gain: np.ndarray, d_a: np.ndarray, slack0: float, slack1: float) -> list[list[tuple[int, int]]]:
    """Best predicted (gain, repair) pairs: the sum of two moves' effects keeps both constraints."""
    flat_gain = gain.ravel()
    flat_a0, flat_a1 = d_a[0].ravel(), d_a[1].ravel()
    finite = np.isfinite(flat_gain)
    found: list[tuple[float, int, int]] = []
    for g in np.argsort(flat_gain)[:_PAIR_GAINS]:
        if not flat_gain[g] < 0:
            break
        total = flat_gain[g] + flat_gain
        ok = finite & (flat_a0[g] + flat_a0 <= slack0) & (flat_a1[g] + flat_a1 >= -slack1) & (total < 0)
        ok[g] = False
        same_n = np.arange(flat_gain.size) % gain.shape[1] == g % gain.shape[1]
        ok &= ~same_n  # two moves at one n may undo or cross each other: not a pair
        if ok.any():
            m = int(np.argmin(np.where(ok, total, np.inf)))
            found.append((float(total[m]), int(g), m))
    found.sort()
    return [[_index(g, gain.shape), _index(m, gain.shape)] for _, g, m in found[:_PAIR_CHECKS]]


def _index(flat: int, shape: tuple[int, ...]) -> tuple[int, int]:
    kind, n = np.unravel_index(int(flat), shape)
    return int(kind), int(n)
