"""Calibrated designs: the paper's rule with a frequentist false-approval guarantee (beyond the paper).

τ_A = 0.95 bounds the *posterior* risk at the moment of approval, not the frequency with
which an unfit controller is approved: the rule looks after every rollout from N_min on,
and each look is another chance to cross τ_A. For a rule monotone in S, P(approve | p) is
non-decreasing in p (``false_approval_rate``), so the frequentist guarantee
sup_{p ≤ p0} P(approve | p) ≤ α is a condition at p0 alone, and the exact programme of
``operating.py`` evaluates it without Monte Carlo error.

The search (:func:`design_rule`) runs over the paper's family (τ_A, τ_R, N_min, N_max) for
a fixed prior, or a few priors:

- Rules sharing N_min are propagated together (``propagate`` over C rules at once), and
  S_{N_min − 1} ~ Binomial starts the programme (nothing is decided before N_min).
- One pass to the budget serves *every* N_max: the rule's decision at n does not depend
  on N_max, so truncating at N_max gives P(approve) = Σ_{n ≤ N_max} P(approve at n) and
  E[N] = Σ_{n ≤ N_max} n P(stop at n) + N_max P(not stopped by N_max).
- Distinct τ give the same lattice more often than not: candidates are deduplicated by
  their thresholds before any programme runs.
- A coarse grid is refined around its best design (finer τ_A and τ_R, every N_min between
  the coarse neighbours).

:func:`calibrate_tau_accept` answers the narrower question "which τ_A makes *this* rule's
false-approval rate ≤ α": P(approve | p0) is non-increasing in τ_A (the approve region
shrinks, the reject region stays), so a bisection over the attainable q_n values finds the
smallest such τ_A exactly.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_open_unit
from clearance.stats.operating import Band, advance, binomial_band, false_approval_rate, fixed_success, propagate
from clearance.stats.posterior import BetaPrior, approval_probability_array
from clearance.stats.rules import BayesianRule, DecisionRule, SPRTRule

R = TypeVar("R", bound=DecisionRule)

OBJECTIVES = ("en-p1", "en-p0", "en-mean", "max-n")
#: Largest budget the search accepts: the q_n table is (budget + 1)² floats.
MAX_BUDGET = 5000
#: Coarse grids. 1 − τ_A on a log scale (the guarantee lives in the tail); τ_R linear.
COARSE_ONE_MINUS_TAU_ACCEPT = np.round(np.geomspace(0.3, 3e-4, 36), 7)
COARSE_TAU_REJECT = (0.005, 0.01, 0.025, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
COARSE_MIN_ROLLOUTS = (1, 5, 10, 15, 20, 25, 30, 40, 50, 60, 80, 100, 125, 150, 200, 250, 300, 400, 500)
#: Priors tried with ``search_prior``: uniform, Jeffreys, and two that lean either way.
SEARCH_PRIORS = ((1.0, 1.0), (0.5, 0.5), (2.0, 1.0), (1.0, 2.0))


@dataclass(frozen=True)
class DesignRequirements:
    """What a design must guarantee, and what it should minimise.

    ``alpha``: sup_{p ≤ p0} P(approve | p) ≤ alpha. ``power``: P(approve | p1) ≥ power.
    ``objective``: ``en-p1`` (E[N | p1], default), ``en-p0`` (E[N | p0]), ``en-mean`` (their mean)
    or ``max-n`` (N_max).
    """

    p0: float = 0.95
    alpha: float = 0.05
    p1: float = 0.99
    power: float = 0.8
    max_budget: int = 1000
    objective: str = "en-p1"
    prior: BetaPrior = field(default_factory=BetaPrior)
    search_prior: bool = False

    def __post_init__(self) -> None:
        check_open_unit("p0", self.p0)
        check_open_unit("alpha", self.alpha)
        check_open_unit("p1", self.p1)
        check_open_unit("power", self.power)
        if self.p1 <= self.p0:
            raise InvalidInputError(expected(f"p1 > p0 = {self.p0}", self.p1))
        budget = check_count("max budget", self.max_budget, minimum=1)
        if budget > MAX_BUDGET:
            raise InvalidInputError(expected(f"a max budget ≤ {MAX_BUDGET}", budget))
        if self.objective not in OBJECTIVES:
            raise InvalidInputError(expected(f"an objective among {list(OBJECTIVES)}", self.objective))


@dataclass(frozen=True)
class FixedNTest:
    """Approve iff at most ``max_failures`` of ``rollouts`` rollouts fail (exact binomial)."""

    rollouts: int
    max_failures: int
    false_approval_rate: float
    power: float


@dataclass(frozen=True)
class Design(Generic[R]):
    """One rule of a family with its exact operating characteristics at p0 and p1."""

    rule: R
    false_approval_rate: float
    power: float
    expected_rollouts_p0: float
    expected_rollouts_p1: float

    def meets(self, req: DesignRequirements) -> bool:
        return self.false_approval_rate <= req.alpha and self.power >= req.power


@dataclass(frozen=True)
class DesignResult:
    """The best design that meets the requirements (``feasible``), else the closest one."""

    requirements: DesignRequirements
    design: Design[BayesianRule]
    feasible: bool
    fixed_n: FixedNTest | None
    candidates: int
    lattices: int
    seconds: float

    def searched(self) -> dict[str, Any]:
        return {"candidate_rules": self.candidates, "distinct_lattices": self.lattices,
                "seconds": round(self.seconds, 3),
                "candidates_per_second": round(self.candidates / max(self.seconds, 1e-9))}


def fixed_n_test(p0: float, alpha: float, p1: float, power: float, limit: int = MAX_BUDGET) -> FixedNTest | None:
    """The smallest N (and its largest k) such that "approve iff F ≤ k" has
    P(F ≤ k | p0) ≤ alpha and P(F ≤ k | p1) ≥ power; None if no N ≤ ``limit`` does.

    Args:
        p0: the capability a false approval is judged against.
        alpha: the largest P(approve | p0).
        p1, power: approve with probability ≥ ``power`` when p = ``p1`` > p0.
        limit: the largest N searched.

    Returns:
        ``FixedNTest(rollouts, max_failures, ...)``, or None when no N ≤ ``limit`` meets both.

    Raises:
        InvalidInputError: a probability outside (0, 1) or p1 ≤ p0.

    >>> t = fixed_n_test(0.95, 0.05, 0.99, 0.8)
    >>> (t.rollouts, t.max_failures)
    (124, 2)
    """
    from scipy import stats  # here, not at import: scipy.stats costs every CLI call ~0.45 s

    p0, alpha, p1, power = (check_open_unit(k, v) for k, v in
                            (("p0", p0), ("alpha", alpha), ("p1", p1), ("power", power)))
    if p1 <= p0:
        raise InvalidInputError(expected(f"p1 > p0 = {p0}", p1))
    limit = check_count("limit", limit, minimum=1)
    # Every N at once (one scipy call costs more than the arithmetic of hundreds of N).
    n = np.arange(1, limit + 1)
    k = stats.binom.ppf(alpha, n, 1.0 - p0).astype(np.int64)  # the smallest k with cdf ≥ alpha
    while True:  # then down to the largest k with cdf ≤ alpha (one step, or none, in practice)
        over = (k >= 0) & (stats.binom.cdf(k, n, 1.0 - p0) > alpha)
        if not over.any():
            break
        k[over] -= 1
    achieved = np.where(k >= 0, stats.binom.cdf(k, n, 1.0 - p1), -np.inf)
    meets = np.flatnonzero(achieved >= power)
    if meets.size == 0:
        return None
    i = int(meets[0])
    return FixedNTest(int(n[i]), int(k[i]), float(stats.binom.cdf(k[i], n[i], 1.0 - p0)), float(achieved[i]))


def _q_table(p0: float, prior: BetaPrior, budget: int) -> np.ndarray:
    """q_n(S) for 0 ≤ S ≤ n ≤ budget, +inf above the diagonal (never approves or rejects)."""
    n, s = np.tril_indices(budget + 1)
    q = np.full((budget + 1, budget + 1), np.inf)
    q[n, s] = approval_probability_array(s, n, p0, prior)
    return q


class _Lattices:
    """The Bayesian rule's (approve_min, reject_max) for any (τ_A, τ_R, N_min), exactly as its
    ``decide_array`` draws them, from per-τ counts over the q_n table computed once."""

    def __init__(self, q: np.ndarray) -> None:
        self.q = q
        self.n = np.arange(q.shape[0])
        self._approve: dict[float, np.ndarray] = {}
        self._reject: dict[float, np.ndarray] = {}

    def get(self, tau_accept: float, tau_reject: float, min_rollouts: int) -> tuple[np.ndarray, np.ndarray]:
        if tau_accept not in self._approve:
            self._approve[tau_accept] = (self.q < tau_accept).sum(axis=1)  # q rises with S
        if tau_reject not in self._reject:
            self._reject[tau_reject] = (self.q <= tau_reject).sum(axis=1) - 1
        deciding = self.n >= min_rollouts
        approve_min = np.where(deciding, self._approve[tau_accept], self.n + 1)
        reject_max = np.where(deciding, self._reject[tau_reject], -1)
        return approve_min, reject_max


@dataclass
class _Best:
    req: DesignRequirements
    design: Design[BayesianRule] | None = None
    key: tuple = ()
    closest: Design[BayesianRule] | None = None
    gap: tuple = ()

    def may_improve(self, far: np.ndarray, en0: np.ndarray, en1: np.ndarray, n: int) -> np.ndarray:
        """Which rules, truncated at n (arrays of shape (C,)), may still give a better design than
        the one held, at some N_max ≥ n. P(approve | p0) and the objective never fall as N_max
        grows, so a rule past α or past the held objective is done. The sums here run in another
        order than ``offer``'s, so the margins keep a rounding-level tie alive."""
        primary = _objective(self.req.objective, en0, en1, np.full(far.shape, float(n)))
        bound = self.key[0] + 1e-9 * max(1.0, abs(self.key[0]))
        return (far <= self.req.alpha * (1.0 + 1e-9)) & (primary <= bound)

    def offer(self, rule_of: Callable[[int, int], BayesianRule], far: np.ndarray, pw: np.ndarray, en0: np.ndarray,
              en1: np.ndarray) -> None:
        """Consider every (candidate, N_max) of one batch; arrays have shape (C, budget + 1)."""
        req = self.req
        ok = (far <= req.alpha) & (pw >= req.power)
        if ok.any():
            nmax = np.broadcast_to(np.arange(far.shape[1]), far.shape)
            primary = _objective(req.objective, en0, en1, nmax)
            # Lexicographic: the objective, then E[N | p1], then E[N | p0], then N_max.
            keys = [np.where(ok, x, np.inf).ravel() for x in (nmax, en0, en1, primary)]
            c, m = np.unravel_index(np.lexsort(keys)[0], far.shape)
            key = (primary[c, m], en1[c, m], en0[c, m], m)
            if self.design is None or key < self.key:
                self.key = key
                self.design = Design(rule_of(c, m), float(far[c, m]), float(pw[c, m]), float(en0[c, m]),
                                     float(en1[c, m]))
        if self.design is None:
            # The guarantee comes first: the closest design keeps α if any can, with the most power.
            excess = np.maximum(far - req.alpha, 0.0)
            keys = [-np.where(np.isfinite(pw), pw, -np.inf).ravel(), excess.ravel()]
            c, m = np.unravel_index(np.lexsort(keys)[0], far.shape)
            gap = (float(excess[c, m]), -float(pw[c, m]))
            if self.closest is None or gap < self.gap:
                self.gap = gap
                self.closest = Design(rule_of(c, m), float(far[c, m]), float(pw[c, m]), float(en0[c, m]),
                                      float(en1[c, m]))


def _objective(objective: str, en0: np.ndarray, en1: np.ndarray, max_n: np.ndarray) -> np.ndarray:
    """What a design minimises first (``DesignRequirements.objective``)."""
    return {"en-p1": en1, "en-p0": en0, "en-mean": 0.5 * (en0 + en1), "max-n": max_n}[objective]


def _evaluate(table: _Lattices, req: DesignRequirements, prior: BetaPrior, taus: list[tuple[float, float]],
              min_rollouts: int, best: _Best) -> tuple[int, int]:
    """Propagate every (τ_A, τ_R) at one N_min; offer all their truncations to ``best``."""
    budget = table.q.shape[0] - 1
    lattices: dict[tuple[bytes, bytes], tuple[float, float]] = {}
    for ta, tr in taus:
        if tr < ta:
            am, rm = table.get(ta, tr, min_rollouts)
            lattices.setdefault((am.tobytes(), rm.tobytes()), (ta, tr))
    if not lattices:
        return 0, 0
    keys = list(lattices)
    approve_min = np.stack([np.frombuffer(k[0], dtype=np.int64) for k in keys])
    reject_max = np.stack([np.frombuffer(k[1], dtype=np.int64) for k in keys])
    p = np.array([req.p0, req.p1])
    approve_pmf, reject_pmf = _bounded_programme(approve_min, reject_max, p, min_rollouts - 1, best)
    far, pw, en0, en1 = _truncations(approve_pmf, reject_pmf)
    valid = np.arange(budget + 1) >= min_rollouts  # N_max < N_min is not a rule of the family
    far = np.where(valid, far, np.inf)
    pw = np.where(valid, pw, -np.inf)

    def rule_of(c: int, m: int) -> BayesianRule:
        ta, tr = lattices[keys[c]]
        return BayesianRule(req.p0, ta, tr, prior, min_rollouts, int(m))

    best.offer(rule_of, far, pw, en0, en1)
    return len(taus) * int(valid.sum()), len(keys)


def _truncations(approve_pmf: np.ndarray, reject_pmf: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For every rule and truncation N_max = 0 … (the last column): P(approve | p0),
    P(approve | p1), E[N | p0], E[N | p1], each of shape (C, N_max + 1)."""
    n = np.arange(approve_pmf.shape[2])
    approve_cum = np.cumsum(approve_pmf, axis=2)
    stop_pmf = approve_pmf + reject_pmf
    stop_cum = np.cumsum(stop_pmf, axis=2)
    expected_n = _truncated_expectation(np.cumsum(stop_pmf * n, axis=2), stop_cum, n)
    return approve_cum[:, 0], approve_cum[:, 1], expected_n[:, 0], expected_n[:, 1]


def _truncated_expectation(stopped_n: np.ndarray, stopped: np.ndarray, n: np.ndarray | int) -> np.ndarray:
    """E[N] of a rule truncated at N_max = n, from Σ_{k ≤ n} k P(stop at k) and P(stopped by n):
    the campaigns still running at n stop there."""
    return stopped_n + n * np.clip(1.0 - stopped, 0.0, None)


#: Rollouts between two looks of the bound in ``_bounded_programme`` (a look costs about as much
#: as a few steps of the programme).
BOUND_EVERY = 25


def _bounded_programme(approve_min: np.ndarray, reject_max: np.ndarray, p: np.ndarray, start: int, best: _Best
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``propagate``'s pmfs, with a branch and bound once ``best`` holds a design that meets the
    requirements (``_Best.may_improve``): a rule none of whose later truncations could be chosen
    is left at zero from there, which the choice never reads."""
    n_rules, n_p, budget = approve_min.shape[0], p.size, approve_min.shape[1] - 1
    approve_pmf = np.zeros((n_rules, n_p, budget + 1))
    reject_pmf = np.zeros((n_rules, n_p, budget + 1))
    alive = np.arange(n_rules)
    # Running sums over n ≤ the last step of the alive rows: P(approved), P(stopped), Σ n P(stop at n).
    approved, stopped, stopped_n = (np.zeros((n_rules, n_p)) for _ in range(3))
    band: Band | None = binomial_band(n_rules, p, start)
    success = fixed_success(p)
    while band is not None and band.n < budget:
        if best.design is not None:  # a look (the first before any step: an N_min past the best's E[N])
            expected_n = _truncated_expectation(stopped_n, stopped, band.n)
            keep = best.may_improve(approved[:, 0], expected_n[:, 0], expected_n[:, 1], band.n)
            alive, band = alive[keep], band.rows(keep)
            approved, stopped, stopped_n = approved[keep], stopped[keep], stopped_n[keep]
            if alive.size == 0:
                break
        first, stop = band.n + 1, min(band.n + BOUND_EVERY, budget)
        a, r = np.zeros((alive.size, n_p, stop + 1 - first)), np.zeros((alive.size, n_p, stop + 1 - first))
        band = advance(approve_min[alive], reject_max[alive], band, stop, success, a, r)
        approve_pmf[alive, :, first:stop + 1], reject_pmf[alive, :, first:stop + 1] = a, r
        approved += a.sum(axis=2)
        stopped += (a + r).sum(axis=2)
        stopped_n += ((a + r) * np.arange(first, stop + 1)).sum(axis=2)
    return approve_pmf, reject_pmf


def _refined(values: np.ndarray, chosen: float, count: int) -> np.ndarray:
    """``count`` values spread between the neighbours of ``chosen`` in a sorted grid."""
    values = np.sort(values)
    i = int(np.argmin(np.abs(values - chosen)))
    lo, hi = values[max(i - 1, 0)], values[min(i + 1, values.size - 1)]
    return np.linspace(lo, hi, count)


def design_rule(req: DesignRequirements) -> DesignResult:
    """Search the paper's rule family for the requirements (see the module docstring).

    Args:
        req: p0, the false-approval bound alpha, the capability p1 to approve with the given
            power, the budget (largest N_max), the objective and the prior(s) to search.

    Returns:
        The best feasible design, or the closest one with ``feasible = False``.

    Raises:
        Nothing of its own: DesignRequirements checks its fields when built (InvalidInputError).
    """
    return _design_rule(req)


@functools.lru_cache(maxsize=32)
def _design_rule(req: DesignRequirements) -> DesignResult:
    """``design_rule``, kept per process: a pure function of the (frozen) requirements, which a
    study asks for on every render and a resumed selection or a notebook again and again."""
    t0 = time.perf_counter()
    priors = [BetaPrior(a, b) for a, b in SEARCH_PRIORS] if req.search_prior else [req.prior]
    candidates = lattices = 0
    best = _Best(req)
    budget = req.max_budget
    tables = {prior: _Lattices(_q_table(req.p0, prior, budget)) for prior in priors}
    for prior, table in tables.items():
        taus = [(1.0 - e, tr) for e in COARSE_ONE_MINUS_TAU_ACCEPT for tr in COARSE_TAU_REJECT]
        mins = [m for m in COARSE_MIN_ROLLOUTS if m <= budget]
        for m in mins:
            c, k = _evaluate(table, req, prior, taus, m, best)
            candidates, lattices = candidates + c, lattices + k
    chosen = best.design or best.closest
    if chosen is not None:
        rule = chosen.rule
        table = tables[rule.prior]
        # Rounded so a rule file reads cleanly; the rounded values are the ones evaluated.
        fine_ta = np.round(1.0 - np.exp(_refined(np.log(COARSE_ONE_MINUS_TAU_ACCEPT),
                                                 math.log(1.0 - rule.tau_accept), 25)), 7)
        fine_tr = np.round(_refined(np.array(COARSE_TAU_REJECT), rule.tau_reject, 9), 4)
        coarse = np.array([m for m in COARSE_MIN_ROLLOUTS if m <= budget])
        i = int(np.searchsorted(coarse, rule.min_rollouts))
        lo, hi = coarse[max(i - 1, 0)], coarse[min(i + 1, coarse.size - 1)]
        taus = [(float(ta), float(tr)) for ta in fine_ta for tr in fine_tr]
        for m in range(int(lo), int(hi) + 1):
            c, k = _evaluate(table, req, rule.prior, taus, m, best)
            candidates, lattices = candidates + c, lattices + k
    final = best.design or best.closest
    if final is None:  # pragma: no cover - the grid always holds at least one rule
        raise InvalidInputError(expected("a budget that admits a rule of the family", budget))
    return DesignResult(req, final, best.design is not None,
                        fixed_n_test(req.p0, req.alpha, req.p1, req.power, limit=budget),
                        candidates, lattices, time.perf_counter() - t0)


def design_sprt(req: DesignRequirements) -> Design[SPRTRule]:
    """Wald's SPRT for the requirements (its nominal α, and β = 1 − power at p1), truncated at
    the N_max ≤ budget that minimises the objective among those meeting both constraints
    exactly — or, when none does, the truncation with the most power that keeps α (its
    ``meets`` says which). A comparator: Wald's bounds are approximate, and truncation moves
    the false-approval rate either way (above α from N_max ≈ 200 at the defaults).

    Args:
        req: the requirements (its prior and ``search_prior`` play no part).

    Returns:
        ``Design`` whose rule is an ``SPRTRule`` and whose numbers are exact (forward programme).
    """
    full = SPRTRule(req.p0, req.p1, req.alpha, round(1.0 - req.power, 12), max_rollouts=req.max_budget)
    th = full.thresholds()
    approve_pmf, reject_pmf, _ = propagate(th.approve_min[None, :], th.reject_max[None, :],
                                           np.array([req.p0, req.p1]))
    n = np.arange(req.max_budget + 1)
    stop_pmf = (approve_pmf + reject_pmf)[0]
    far, pw = np.cumsum(approve_pmf[0], axis=1)
    expected_n = _truncated_expectation(np.cumsum(stop_pmf * n, axis=1), np.cumsum(stop_pmf, axis=1), n)
    en0, en1 = expected_n
    primary = _objective(req.objective, en0, en1, n.astype(float))
    ok = (far <= req.alpha) & (pw >= req.power) & (n >= 1)
    if ok.any():
        m = int(np.argmin(np.where(ok, primary, np.inf)))
    else:
        keeps = (far <= req.alpha) & (n >= 1)
        m = int(np.argmax(np.where(keeps, pw, -np.inf))) if keeps.any() else 1
    rule = SPRTRule(req.p0, req.p1, req.alpha, round(1.0 - req.power, 12), max_rollouts=m)
    return Design(rule, float(far[m]), float(pw[m]), float(en0[m]), float(en1[m]))


def calibrate_tau_accept(rule: BayesianRule, alpha: float) -> BayesianRule:
    """The rule with the smallest τ_A (other parameters kept) whose exact
    false-approval rate is ≤ ``alpha``.

    Args:
        rule: the rule whose τ_A is lowered or raised (τ_R, prior, N_min, N_max kept).
        alpha: the false-approval rate to stay under, in (0, 1).

    Returns:
        The calibrated ``BayesianRule``.

    Raises:
        InvalidInputError: ``alpha`` outside (0, 1), or no τ_A < 1 reaches it.

    >>> r = calibrate_tau_accept(BayesianRule(), 0.05)
    >>> false_approval_rate(r) <= 0.05 < false_approval_rate(BayesianRule())
    True
    """
    alpha = check_open_unit("alpha", alpha)
    n = np.arange(rule.min_rollouts, rule.max_rollouts + 1)
    s = np.arange(rule.max_rollouts + 1)
    nn, ss = np.meshgrid(n, s, indexing="ij")
    inside = ss <= nn
    q = approval_probability_array(ss[inside], nn[inside], rule.p0, rule.prior)
    # The approve region changes only at attainable q values: bisect over them.
    levels = np.unique(q[(q > rule.tau_reject) & (q < 1.0)])

    def with_tau(tau: float) -> BayesianRule:
        return BayesianRule(rule.p0, float(tau), rule.tau_reject, rule.prior, rule.min_rollouts, rule.max_rollouts)

    lo, hi = 0, levels.size  # invariant: levels[hi] (or "never approve") meets alpha
    while lo < hi:
        mid = (lo + hi) // 2
        if false_approval_rate(with_tau(levels[mid])) <= alpha:
            hi = mid
        else:
            lo = mid + 1
    if hi == levels.size:
        raise InvalidInputError(expected(f"a rule that can approve with false-approval rate ≤ {alpha:g}",
                                         f"none with τ_R = {rule.tau_reject:g}, N_max = {rule.max_rollouts}"))
    return with_tau(levels[hi])
