"""The guarantees, measured: repeated campaigns at a known capability against the exact OC.

On the calibration domain every rollout is a Bernoulli(p) draw from the seed tree, so the
capability is known exactly and a campaign's outcome stream is reproducible without the
engine (``bernoulli_outcomes``, checked against real campaigns in the tests). Campaign c
uses the master seed ``CALIBRATION_SEED + c`` (candidate j of a selection the seed
``candidate_master_seed`` gives): independent campaigns, the same draws at every p (common
random numbers across the p grid, which leaves each p's campaigns independent).

Every row: the campaigns, how many approved, the observed frequency with its exact 99 %
Clopper–Pearson interval, the exact probability (the forward programme) — and whether the
interval holds it. For a selection the exact value is not available; its row carries the
family-wise bound instead, and the naive "validate each, take the first approve" beside it.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from clearance._spawned import first_uniforms
from clearance.domains.calibration import NOISE_CHILD
from clearance.rollout.seeds import candidate_master_seed
from clearance.stats import DecisionRule, operating_characteristics
from clearance.stats.selection import Allocation, family_wise_bound, simulate_selection

#: Master seed of calibration campaign 0 (campaign c: + c).
CALIBRATION_SEED = 20_261_215
LEVEL = 0.99


def draws(master_seed: int, start: int, stop: int) -> np.ndarray:
    """The calibration domain's u of rollouts start … stop − 1 of a campaign (safe iff u < p)."""
    return first_uniforms(master_seed, np.arange(start, stop), NOISE_CHILD)


def interval(hits: int, trials: int, level: float = LEVEL) -> tuple[float, float]:
    """The exact (Clopper–Pearson) two-sided interval of a binomial proportion."""
    from scipy import stats as sps  # here, not at import: scipy.stats costs every CLI call ~0.45 s

    tail = (1.0 - level) / 2.0
    lo = 0.0 if hits == 0 else float(sps.beta.ppf(tail, hits, trials - hits + 1))
    hi = 1.0 if hits == trials else float(sps.beta.ppf(1.0 - tail, hits + 1, trials - hits))
    return lo, hi


def frequency_row(label: str, p: float, hits: int, trials: int, exact: float | None, **extra: Any) -> dict[str, Any]:
    lo, hi = interval(hits, trials)
    row = {"rule": label, "p": p, "campaigns": trials, "approved": hits, "observed": hits / trials,
           "interval_99_low": lo, "interval_99_high": hi, "exact": exact}
    if exact is not None:
        row["exact_within_interval"] = bool(lo <= exact <= hi)
    return {**row, **extra}


class Streams:
    """Draws of many calibration campaigns, generated once up to the longest horizon asked."""

    def __init__(self, campaigns: int, horizon: int, seed: int = CALIBRATION_SEED) -> None:
        self.u = first_uniforms(seed + np.arange(campaigns)[:, None], np.arange(horizon)[None, :], NOISE_CHILD)

    def approvals(self, rule: DecisionRule, p: float) -> int:
        """How many of the campaigns ``rule`` approves at capability p (run_sequential, vectorized)."""
        th = rule.thresholds()
        n_max = rule.max_rollouts
        s = np.cumsum(self.u[:, :n_max] < p, axis=1)
        n = np.arange(1, n_max + 1)
        approve = s >= th.approve_min[n]
        reject = s <= th.reject_max[n]
        decided = approve | reject
        first = np.where(decided.any(axis=1), decided.argmax(axis=1), n_max - 1)
        return int(approve[np.arange(len(s)), first].sum())


def approval_rows(rules: dict[str, DecisionRule], p_values: Sequence[float], streams: Streams) -> list[dict[str, Any]]:
    rows = []
    for label, rule in rules.items():
        exact = operating_characteristics(rule, list(p_values)).approve
        for p, e in zip(p_values, exact):
            rows.append(frequency_row(label, float(p), streams.approvals(rule, p), streams.u.shape[0], float(e)))
    return rows


def selection_row(rule: DecisionRule, k: int, p: float, repetitions: int, batch: int = 10,
                  seed: int = CALIBRATION_SEED) -> dict[str, Any]:
    """k candidates all at p, ``repetitions`` independent selections (--goal first, independent seeds)."""
    allocation = Allocation(rule, batch=batch)
    approved = used = 0
    for r in range(repetitions):
        masters = [candidate_master_seed(seed + r, j) for j in range(k)]

        def source(j: int, start: int, stop: int, m: list[int] = masters) -> np.ndarray:
            return (cached_draws(m[j], start, stop) < p).astype(np.int8)

        chosen, _, spent = simulate_selection(allocation, k, source)
        approved += chosen is not None
        used += spent
    bound = family_wise_bound(rule, k)
    return frequency_row(f"select, k = {k}", p, approved, repetitions, None, family_wise_bound=bound,
                         bound_within_interval=None, mean_rollouts=used / repetitions)


#: Draws generated at a time for a selection's candidate, which reads them in turns of 10: one
#: array computation costs about as much for 100 draws as for 20 (``clearance._spawned``).
_BLOCK = 100


@functools.lru_cache(maxsize=4096)
def _cached_block(master_seed: int, block: int) -> np.ndarray:
    return draws(master_seed, block * _BLOCK, block * _BLOCK + _BLOCK)


def cached_draws(master_seed: int, start: int, stop: int) -> np.ndarray:
    """Draws start … stop − 1, generated in blocks (a selection reads a candidate in turns)."""
    blocks = range(start // _BLOCK, (stop - 1) // _BLOCK + 1) if stop > start else range(0)
    joined = np.concatenate([_cached_block(master_seed, b) for b in blocks]) if blocks else np.zeros(0)
    offset = (start // _BLOCK) * _BLOCK
    return joined[start - offset: stop - offset]


def first_of_k_row(rule: DecisionRule, k: int, p: float, streams: Streams, label: str) -> dict[str, Any]:
    """"Validate each of k, take the first approve": the campaigns grouped k at a time."""
    per = streams.u.shape[0] // k
    th = rule.thresholds()
    n_max = rule.max_rollouts
    s = np.cumsum(streams.u[: per * k, :n_max] < p, axis=1)
    n = np.arange(1, n_max + 1)
    approve, reject = s >= th.approve_min[n], s <= th.reject_max[n]
    decided = approve | reject
    first = np.where(decided.any(axis=1), decided.argmax(axis=1), n_max - 1)
    approved = approve[np.arange(per * k), first].reshape(per, k).any(axis=1)
    single = float(operating_characteristics(rule, [p]).approve[0])
    return frequency_row(label, p, int(approved.sum()), per, 1.0 - (1.0 - single) ** k)


def reliability_rows(rule: DecisionRule, prior: tuple[float, float], campaigns: int, p0: float, bins: int = 5,
                     seed: int = CALIBRATION_SEED + 7_777_777, at_approval: bool = True) -> list[dict[str, Any]]:
    """Among campaigns with q in a bin, the fraction whose true p ≥ p0, each campaign's p drawn from
    Uniform(prior[0], prior[1]) (from the seed tree).

    ``at_approval``: the sequential campaigns that approved, q at their stopping time (quantile
    bins: q at approval sits just above τ_A); else every fixed campaign of N_max rollouts, q_N in
    ``bins`` equal bins of [0, 1] — the whole range of the posterior's claims."""
    n_max = rule.max_rollouts
    truth = np.random.default_rng(np.random.SeedSequence(seed)).uniform(prior[0], prior[1], size=campaigns)
    u = Streams(campaigns, n_max, seed=seed + 1).u
    s = np.cumsum(u < truth[:, None], axis=1)
    if at_approval:
        th = rule.thresholds()
        n = np.arange(1, n_max + 1)
        approve, reject = s >= th.approve_min[n], s <= th.reject_max[n]
        decided = approve | reject
        first = np.where(decided.any(axis=1), decided.argmax(axis=1), n_max - 1)
        chosen = np.flatnonzero(approve[np.arange(campaigns), first])
        q = np.array([rule.statistic(int(s[c, first[c]]), int(first[c] + 1)) for c in chosen])
        edges = np.quantile(q, np.linspace(0, 1, bins + 1)) if q.size else np.zeros(bins + 1)
    else:
        chosen = np.arange(campaigns)
        q = np.array([rule.statistic(int(k), n_max) for k in s[:, -1]])
        edges = np.linspace(0.0, 1.0, bins + 1)
    fit = truth[chosen] >= p0
    label = f"p ~ U({prior[0]:g}, {prior[1]:g})" + ("" if at_approval else f", q_N of fixed {n_max}-rollout campaigns")
    rows = []
    for b in range(bins):
        inside = (q >= edges[b]) & ((q < edges[b + 1]) if b < bins - 1 else (q <= edges[b + 1]))
        if inside.any():
            hits = int(fit[inside].sum())
            lo, hi = interval(hits, int(inside.sum()))
            rows.append({"prior": label, "q_low": float(edges[b]), "q_high": float(edges[b + 1]),
                         "mean_q": float(q[inside].mean()), "campaigns_in_bin": int(inside.sum()),
                         "fraction_p_at_least_p0": hits / int(inside.sum()), "interval_99_low": lo,
                         "interval_99_high": hi})
    return rows
