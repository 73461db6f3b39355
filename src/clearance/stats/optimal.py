"""The optimal truncated sequential test of p ≤ p0 against p = p1 (beyond the paper).

Among *all* tests that stop by N_max, the one that minimises the expected number of
rollouts — E[N | p1], E[N | p0] or their mean — subject to

    sup_{p ≤ p0} P(approve | p) ≤ α   and   P(approve | p1) ≥ power,

is found by Lagrangian relaxation. For multipliers λ = (λ0, λ1) ≥ 0 the relaxed problem

    minimise  E_c[N] + λ0 P(approve | p0) − λ1 P(approve | p1)

has no constraints and is solved exactly by backward induction over the states (n, F):
with path weights w_j(n, F) = p_j^(n−F) (1 − p_j)^F, and every value divided by w1 (so
nothing under- or overflows), the value of a state is

    v(n, F) = min( λ0 L − λ1,  0,  c(n, F) + p1 v(n+1, F) + (1 − p1) v(n+1, F+1) )
               approve        reject   continue

with L = w0 / w1 the likelihood ratio and c the cost of one more rollout under the
measure minimised. The dual function g(λ) = v(0, 0) − λ0 α + λ1 power is concave, and
by linear-programming duality its maximum equals the best value of any *randomized*
test: that maximum is the lower bound reported. It is found by Kelley's cutting planes
(each evaluation of g gives a supporting plane from the OC of its minimising test).

A deterministic test is then chosen among the minimisers of g near the optimal λ (the
randomized optimum mixes at most three of them): the feasible one with the smallest
objective, its operating characteristics recomputed by the forward programme of
``operating.py`` (an independent method), which has the last word on feasibility.

For a boundary test monotone in S, P(approve | p) is non-decreasing in p, so the
condition at p0 is the condition on all of [0, p0] (``operating.false_approval_rate``).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_open_unit
from clearance.stats.design import fixed_n_test
from clearance.stats.exchange import improve
from clearance.stats.operating import operating_characteristics
from clearance.stats.posterior import BetaPrior
from clearance.stats.rules import BoundaryRule
from clearance.stats.separation import separation

#: What a test may minimise: E[N | p1], E[N | p0], or their mean.
MINIMIZE = ("p1", "p0", "both")
#: Weight on the other expectation, so that among tests equal in the objective the one that
#: also stops sooner at the other capability wins (a tie-break, not a trade: 1e-4 rollouts
#: of the objective per rollout of the other).
TIE_BREAK = 1e-4
#: The largest horizon searched: the programme holds an (N_max + 1)² table of likelihood ratios.
MAX_OPTIMAL_HORIZON = 5000
#: log L is capped here: a state this deep in failures is rejected at any multiplier in range.
_LOG_RATIO_CAP = 600.0
#: Multipliers are searched in [0, bound]; E[N] ≤ N_max bounds any useful price of a constraint.
_MULTIPLIER_BOUND = 1e7
_MAX_PLANES = 300


@dataclass(frozen=True)
class _Policy:
    """One minimiser of the Lagrangian and its operating characteristics at p0 and p1."""

    approve_max_failures: np.ndarray  # a(n), n = 1 … N_max (−1: no approval at n)
    reject_min_failures: np.ndarray  # r(n) (n + 1: no rejection at n)
    approve: tuple[float, float]  # P(approve | p0), P(approve | p1), never stopping at n = 0
    expected_rollouts: tuple[float, float]  # E[N | p0], E[N | p1], likewise
    root: tuple[float, float, float, float]  # the same four with the root's own choice: the dual's plane


@dataclass(frozen=True)
class OptimalDesign:
    """The returned deterministic test and the bound no test of the horizon can beat."""

    rule: BoundaryRule
    feasible: bool
    false_approval_rate: float
    power: float
    expected_rollouts_p0: float
    expected_rollouts_p1: float
    lower_bound: float  # the randomized optimum of the objective (the dual's maximum); inf: no test can
    minimize: str
    planes: int
    seconds: float

    @property
    def objective(self) -> float:
        return _objective(self.minimize, self.expected_rollouts_p0, self.expected_rollouts_p1)

    @property
    def gap(self) -> float:
        """Relative distance of the returned test's objective above the lower bound (nan if infeasible)."""
        if not self.feasible or not 0.0 < self.lower_bound < math.inf:
            return math.nan
        return self.objective / self.lower_bound - 1.0


def _objective(minimize: str, en0: float, en1: float) -> float:
    return {"p1": en1, "p0": en0, "both": 0.5 * (en0 + en1)}[minimize]


def _costs(minimize: str, tie_break: float = 0.0) -> tuple[float, float]:
    """(c0, c1): the cost of a rollout is c0 w0 + c1 w1 (in units of the path weights)."""
    return {"p1": (tie_break, 1.0), "p0": (1.0, tie_break), "both": (0.5, 0.5)}[minimize]


class _Programme:
    """Backward induction for one (p0, p1, N_max, objective) at any multipliers."""

    def __init__(self, p0: float, p1: float, horizon: int, minimize: str) -> None:
        self.p0, self.p1, self.horizon = p0, p1, horizon
        self.c0, self.c1 = _costs(minimize)
        step_s, step_f = math.log(p0 / p1), math.log((1.0 - p0) / (1.0 - p1))
        # Row n holds L(n, F) for F = 0 … n (the rest unused).
        n = np.arange(horizon + 1)[:, None]
        f = np.arange(horizon + 1)[None, :]
        self.ratio = np.exp(np.minimum((n - f) * step_s + f * step_f, _LOG_RATIO_CAP))

    def solve(self, lam0: float, lam1: float) -> _Policy:
        p0, p1, big_n = self.p0, self.p1, self.horizon
        approve_max = np.empty(big_n + 1, dtype=np.int64)
        reject_min = np.empty(big_n + 1, dtype=np.int64)
        value = np.zeros(0)
        # Per state: P(approve | p_j) and the expected rollouts still to come, under the policy.
        a0 = a1 = e0 = e1 = np.zeros(0)
        for n in range(big_n, -1, -1):
            ratio = self.ratio[n, : n + 1]
            approve_cost = lam0 * ratio - lam1
            if n == big_n:
                go_on = np.full(n + 1, np.inf)
                c_a0 = c_a1 = c_e0 = c_e1 = np.zeros(n + 1)
            else:
                go_on = self.c0 * ratio + self.c1 + p1 * value[:-1] + (1.0 - p1) * value[1:]
                c_a0 = p0 * a0[:-1] + (1.0 - p0) * a0[1:]
                c_a1 = p1 * a1[:-1] + (1.0 - p1) * a1[1:]
                c_e0 = 1.0 + p0 * e0[:-1] + (1.0 - p0) * e0[1:]
                c_e1 = 1.0 + p1 * e1[:-1] + (1.0 - p1) * e1[1:]
            if n == 0:
                root = _root_choice(approve_cost[0], go_on[0], (c_a0[0], c_a1[0], c_e0[0], c_e1[0]))
                approve, expected_n = (float(c_a0[0]), float(c_a1[0])), (float(c_e0[0]), float(c_e1[0]))
                break
            approving = approve_cost < np.minimum(0.0, go_on)
            rejecting = ~approving & (0.0 <= go_on)
            stop = approving | rejecting
            value = np.where(approving, approve_cost, np.where(rejecting, 0.0, go_on))
            a0 = np.where(stop, approving, c_a0)
            a1 = np.where(stop, approving, c_a1)
            e0 = np.where(stop, 0.0, c_e0)
            e1 = np.where(stop, 0.0, c_e1)
            approve_max[n] = _prefix_length(approving) - 1
            reject_min[n] = n + 1 - _prefix_length(rejecting[::-1])
        return _Policy(approve_max[1:], reject_min[1:], approve, expected_n, root)


def _root_choice(approve_cost: float, go_on: float, cont: tuple[float, float, float, float]
                 ) -> tuple[float, float, float, float]:
    """(P0(approve), P1(approve), E0[N], E1[N]) of the root's best choice, stopping at n = 0 allowed."""
    best = min(approve_cost, 0.0, go_on)
    if best == go_on:
        return cont
    return (1.0, 1.0, 0.0, 0.0) if best == approve_cost else (0.0, 0.0, 0.0, 0.0)


def _prefix_length(flags: np.ndarray) -> int:
    """Number of leading True values (the contiguous stopping region from the boundary)."""
    first_miss = int(np.argmin(flags))  # the first False (argmin of booleans), 0 when all are True
    return first_miss if not flags[first_miss] else int(flags.size)


class _Dual:
    """Kelley's cutting planes on the concave dual g(λ) = min_test [E_c N + λ·(constraint gaps)]."""

    def __init__(self, programme: _Programme, alpha: float, power: float) -> None:
        self.programme, self.alpha, self.power = programme, alpha, power
        self.planes: list[tuple[float, float, float]] = []  # g(λ) ≤ c + λ0 d0 + λ1 d1
        self.policies: list[_Policy] = []
        self.best_value, self.best_lambda = -math.inf, (0.0, 0.0)

    def evaluate(self, lam0: float, lam1: float) -> float:
        policy = self.programme.solve(lam0, lam1)
        a0, a1, e0, e1 = policy.root
        prog = self.programme
        cost = prog.c0 * e0 + prog.c1 * e1
        d0, d1 = a0 - self.alpha, self.power - a1
        value = float(cost + lam0 * d0 + lam1 * d1)
        self.planes.append((cost, d0, d1))
        self.policies.append(policy)
        if value > self.best_value:
            self.best_value, self.best_lambda = value, (lam0, lam1)
        return value

    def maximise(self, tolerance: float) -> None:
        lam = (1.0, 1.0)
        for _ in range(_MAX_PLANES):
            self.evaluate(*lam)
            upper, lam = self._model_maximum()
            if upper - self.best_value <= tolerance * max(abs(self.best_value), 1.0):
                return

    def _model_maximum(self) -> tuple[float, tuple[float, float]]:
        from scipy import optimize  # here, not at import: scipy.optimize costs every CLI call ~0.14 s

        # maximise t subject to t ≤ c_k + λ·d_k for every plane; variables (t, λ0, λ1).
        planes = np.array(self.planes)
        a_ub = np.column_stack([np.ones(len(planes)), -planes[:, 1], -planes[:, 2]])
        res = optimize.linprog([-1.0, 0.0, 0.0], A_ub=a_ub, b_ub=planes[:, 0],
                               bounds=[(None, None), (0.0, _MULTIPLIER_BOUND), (0.0, _MULTIPLIER_BOUND)],
                               method="highs")
        if res.status != 0:  # pragma: no cover - the model is bounded by the box
            return math.inf, self.best_lambda
        return float(-res.fun), (float(res.x[1]), float(res.x[2]))


def optimal_test(p0: float = 0.95, alpha: float = 0.05, p1: float = 0.99, power: float = 0.8,
                 max_rollouts: int = 171, minimize: str = "p1", prior: BetaPrior | None = None) -> OptimalDesign:
    """The deterministic boundary test of horizon ``max_rollouts`` that minimises E[N] (see module).

    Args:
        p0: the capability a false approval is judged against.
        alpha: the largest sup_{p ≤ p0} P(approve | p).
        p1, power: P(approve | p1) ≥ ``power``, p1 > p0.
        max_rollouts: the horizon N_max (every test considered stops by then).
        minimize: ``p1`` (E[N | p1]), ``p0`` (E[N | p0]) or ``both`` (their mean).
        prior: the Beta prior the returned rule reports q_n with (the decisions do not use it).

    Returns:
        ``OptimalDesign``: the rule, its exact OC at p0 and p1 (forward programme), whether it
        meets both constraints, and the randomized optimum as ``lower_bound``.

    Raises:
        InvalidInputError: a probability outside (0, 1), p1 ≤ p0, an unknown ``minimize``,
            or a horizon outside 1 … ``MAX_OPTIMAL_HORIZON``.
    """
    return _optimal_test(_Requirements.checked(p0, alpha, p1, power, max_rollouts, minimize, prior))


@functools.lru_cache(maxsize=32)
def _optimal_test(req: _Requirements) -> OptimalDesign:
    """``optimal_test`` of checked requirements, kept per process: a pure function of them (a
    selection designs its candidates' table on every call; a study, the same table three times)."""
    t0 = time.perf_counter()
    dual = _Dual(_Programme(req.p0, req.p1, req.horizon, req.minimize), req.alpha, req.power)
    dual.maximise(tolerance=1e-9)
    _probe_around(dual)
    chosen, feasible = _best_deterministic(dual.policies, req)
    if feasible:
        chosen = _exchanged(chosen, req)
    # Without a feasible randomized test the dual is unbounded: there is no bound to report.
    limit = separation(req.p0, req.alpha, req.power, req.horizon).p1_any_test
    lower = dual.best_value if limit is not None and limit <= req.p1 else math.inf
    return OptimalDesign(rule=chosen.rule, feasible=feasible, false_approval_rate=chosen.false_approval_rate,
                         power=chosen.power, expected_rollouts_p0=chosen.expected_rollouts_p0,
                         expected_rollouts_p1=chosen.expected_rollouts_p1, lower_bound=lower,
                         minimize=req.minimize, planes=len(dual.planes), seconds=time.perf_counter() - t0)


@dataclass(frozen=True)
class _Requirements:
    p0: float
    alpha: float
    p1: float
    power: float
    horizon: int
    minimize: str
    prior: BetaPrior | None

    @classmethod
    def checked(cls, p0: object, alpha: object, p1: object, power: object, horizon: object, minimize: str,
                prior: BetaPrior | None) -> _Requirements:
        p0_, alpha_, p1_, power_ = (check_open_unit(k, v) for k, v in
                                    (("p0", p0), ("alpha", alpha), ("p1", p1), ("power", power)))
        if p1_ <= p0_:
            raise InvalidInputError(expected(f"p1 > p0 = {p0_}", p1_))
        n = check_count("max rollouts", horizon, minimum=1)
        if n > MAX_OPTIMAL_HORIZON:
            raise InvalidInputError(expected(f"max rollouts ≤ {MAX_OPTIMAL_HORIZON} for the optimal test", n))
        if minimize not in MINIMIZE:
            raise InvalidInputError(expected(f"minimize among {list(MINIMIZE)}", minimize))
        return cls(p0_, alpha_, p1_, power_, n, minimize, prior)

    def score(self, en0: float, en1: float) -> float:
        return _objective(self.minimize, en0, en1)

    def checked_table(self, approve: np.ndarray, reject: np.ndarray) -> _Checked:
        """The table as a rule (cut at the first n that decides every state: later rows are
        never reached), with its OC at p0 and p1 from the forward programme."""
        closed = np.flatnonzero(approve + 1 >= reject)
        end = int(closed[0]) + 1 if closed.size else approve.size
        rule = BoundaryRule(p0=self.p0, approve_max_failures=approve[:end].tolist(),
                            reject_min_failures=reject[:end].tolist(), alpha=self.alpha, p1=self.p1,
                            power=self.power, prior=self.prior)
        oc = operating_characteristics(rule, [self.p0, self.p1])
        return _Checked(rule, approve, reject, float(oc.approve[0]), float(oc.approve[1]),
                        float(oc.expected_rollouts[0]), float(oc.expected_rollouts[1]))

    def meets(self, c: _Checked) -> bool:
        return c.false_approval_rate <= self.alpha and c.power >= self.power


class _Checked(NamedTuple):
    """A table (its full-horizon rows and the rule cut from them) with its OC at p0 and p1."""

    rule: BoundaryRule
    approve: np.ndarray
    reject: np.ndarray
    false_approval_rate: float
    power: float
    expected_rollouts_p0: float
    expected_rollouts_p1: float


def _probe_around(dual: _Dual) -> None:
    """Evaluate g at small moves of the optimal λ: each side of a kink gives another minimiser."""
    lam0, lam1 = dual.best_lambda
    for r0 in (0.995, 1.0, 1.005):
        for r1 in (0.995, 1.0, 1.005):
            if (r0, r1) != (1.0, 1.0):
                dual.evaluate(lam0 * r0, lam1 * r1)


def _best_deterministic(policies: list[_Policy], req: _Requirements) -> tuple[_Checked, bool]:
    """The feasible table with the smallest objective, feasibility by the forward programme.

    Candidates are ranked by the backward programme's numbers (a 1e-9 slack, so a test on a
    constraint's edge is not lost to rounding), then checked in that order by the forward
    programme, whose verdict stands; the smallest fixed-N test competes too (it is feasible
    where every minimiser near the optimal λ misses a constraint by a little). With none
    feasible: the one that keeps α with most power."""
    unique: dict[tuple[bytes, bytes], _Policy] = {}
    for policy in policies:
        unique.setdefault((policy.approve_max_failures.tobytes(), policy.reject_min_failures.tobytes()), policy)
    found = [] if (fixed := _fixed_n_table(req)) is None else [fixed]
    for policy in sorted(unique.values(), key=lambda q: req.score(*q.expected_rollouts)):
        if policy.approve[0] <= req.alpha + 1e-9 and policy.approve[1] >= req.power - 1e-9:
            checked = req.checked_table(policy.approve_max_failures, policy.reject_min_failures)
            if req.meets(checked):
                found.append(checked)
                break
    if found:
        return min(found, key=lambda c: req.score(c.expected_rollouts_p0, c.expected_rollouts_p1)), True
    keeps = [q for q in unique.values() if q.approve[0] <= req.alpha] or list(unique.values())
    closest = max(keeps, key=lambda q: (q.approve[1], -q.approve[0]))
    return req.checked_table(closest.approve_max_failures, closest.reject_min_failures), False


def _fixed_n_table(req: _Requirements) -> _Checked | None:
    """The smallest fixed-N test that meets both constraints, as a table on the full horizon
    (a start for the exchange search when no Lagrangian minimiser is feasible; rows after its
    N reject everything and are never reached)."""
    test = fixed_n_test(req.p0, req.alpha, req.p1, req.power, limit=req.horizon)
    if test is None:
        return None
    n = np.arange(1, req.horizon + 1)
    approve = np.where(n < test.rollouts, -1, np.where(n == test.rollouts, test.max_failures, -1))
    reject = np.where(n < test.rollouts, n + 1, np.where(n == test.rollouts, test.max_failures + 1, 0))
    checked = req.checked_table(approve, reject)
    return checked if req.meets(checked) else None


def _exchanged(start: _Checked, req: _Requirements) -> _Checked:
    """The exchange search's local optimum from ``start`` (``exchange.py``), if the forward
    programme confirms it is feasible and better; else ``start``."""
    approve, reject = improve(start.approve, start.reject, req.p0, req.p1, req.alpha, req.power,
                              _costs(req.minimize, TIE_BREAK))
    better = req.checked_table(approve, reject)
    if req.meets(better) and (req.score(better.expected_rollouts_p0, better.expected_rollouts_p1)
                              < req.score(start.expected_rollouts_p0, start.expected_rollouts_p1)):
        return better
    return start
