"""Exact operating characteristics of a decision rule (beyond the paper).

For a true capability p, the outcomes are i.i.d. Bernoulli(p) and every rule here is a
boundary on the (n, S_n) lattice, so the probability of every path class is a finite sum:
a forward dynamic programme over n carries the distribution of S_n among the campaigns
that have not stopped yet and peels off the mass that crosses a boundary. The result is
exact (no Monte Carlo error) and costs O(N_max · width of the continuation band) per p.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count
from clearance.stats.rules import APPROVE_CODE, REJECT_CODE, DecisionRule


@dataclass(frozen=True)
class OperatingCharacteristics:
    """Operating characteristics on a grid of true capabilities p.

    Arrays have shape (P,) except ``stopping_time_pmf``, shape (P, N_max + 1), whose
    column n is P(N_π = n | p); undecided campaigns stop at N_max.
    """

    p: np.ndarray
    approve: np.ndarray
    reject: np.ndarray
    undecided: np.ndarray
    expected_rollouts: np.ndarray
    stopping_time_pmf: np.ndarray
    approve_by_n: np.ndarray  # shape (P, N_max + 1): P(approved at or before n | p)

    def saving(self, max_rollouts: int) -> np.ndarray:
        """Expected relative validation saving 1 − E[N_π]/N_max (subsec:efficiency)."""
        return 1.0 - self.expected_rollouts / max_rollouts


def check_probabilities(p: object, name: str = "p") -> np.ndarray:
    arr = np.atleast_1d(np.asarray(p, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise InvalidInputError(expected(f"{name} to be a non-empty list of probabilities", p))
    bad = ~np.isfinite(arr) | (arr < 0.0) | (arr > 1.0)
    if bad.any():
        raise InvalidInputError(expected(f"{name} in [0, 1]", float(arr[bad][0])))
    return arr


def propagate(approve_min: np.ndarray, reject_max: np.ndarray, p: np.ndarray, start: int = 0
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The forward programme for C monotone rules and P capabilities at once.

    Args:
        approve_min, reject_max: shape (C, N + 1), each row a rule's lattice (``Thresholds``).
        p: shape (P,), true capabilities.
        start: the rules decide nothing at n ≤ ``start``, so S_start ~ Binomial(start, p)
            starts the programme there (the paper's rule before N_min).

    Returns:
        ``approve_pmf``, ``reject_pmf``, shape (C, P, N + 1): P(stop at n with that decision);
        ``undecided``, shape (C, P): the mass still continuing at N.
    """
    return band_programme(approve_min, reject_max, binomial_band(approve_min.shape[0], p, start).mass, lo=0,
                          start=start, success=fixed_success(p))


SuccessLaw = Callable[[int, int, int], np.ndarray]


@dataclass(frozen=True)
class Band:
    """The continuing mass after rollout ``n``: ``mass[c, j, w]`` = P(rule c has not stopped and
    S_n = ``lo`` + w | the j-th capability), on one band of S shared by the C rules."""

    n: int
    lo: int
    mass: np.ndarray

    def rows(self, keep: np.ndarray) -> Band:
        return Band(self.n, self.lo, self.mass[keep])


def binomial_band(n_rules: int, p: np.ndarray, start: int) -> Band:
    """The band at n = ``start`` of rules that decide nothing before: S_start ~ Binomial(start, p)."""
    from scipy import stats

    if start == 0:
        return Band(0, 0, np.ones((n_rules, p.size, 1)))
    pmf = stats.binom.pmf(np.arange(start + 1), start, p[:, None])
    return Band(start, 0, np.broadcast_to(pmf, (n_rules, p.size, start + 1)).copy())


def fixed_success(p: np.ndarray) -> SuccessLaw:
    """The success law of i.i.d. Bernoulli(p) rollouts, one p per column."""
    safe = p[None, :, None]
    return lambda n, lo, width: safe


def band_programme(approve_min: np.ndarray, reject_max: np.ndarray, cont: np.ndarray, lo: int, start: int,
                   success: SuccessLaw) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Carry the continuing mass of S from n = ``start`` to N through the rules' stopping band.

    The one entry to the band propagation (``advance``) for a whole pass: ``propagate`` (a fixed
    capability per column) and ``predictive_probability`` (the Beta-binomial predictive, whose
    per-rollout success probability depends on S) both run it.

    Args:
        approve_min, reject_max: shape (C, N + 1), the rules' lattices.
        cont: shape (C, P, w), the mass at n = ``start`` on S = ``lo`` … ``lo`` + w − 1.
        success: ``success(n, lo, width)`` → the probability that rollout n is safe given
            S_{n−1} = ``lo`` … ``lo`` + width − 1, broadcastable to (C, P, width).

    Returns:
        As ``propagate``.
    """
    n_rules, n_p, big_n = cont.shape[0], cont.shape[1], approve_min.shape[1] - 1
    approve_pmf = np.zeros((n_rules, n_p, big_n + 1))
    reject_pmf = np.zeros((n_rules, n_p, big_n + 1))
    band = advance(approve_min, reject_max, Band(start, lo, cont), big_n, success,
                   approve_pmf[:, :, start + 1:], reject_pmf[:, :, start + 1:])
    return approve_pmf, reject_pmf, np.zeros((n_rules, n_p)) if band is None else band.mass.sum(axis=2)


def advance(approve_min: np.ndarray, reject_max: np.ndarray, band: Band, stop: int, success: SuccessLaw,
            approve_out: np.ndarray, reject_out: np.ndarray) -> Band | None:
    """Steps n = ``band.n`` + 1 … ``stop`` of the programme; P(approve at n) and P(reject at n)
    go to column n − ``band.n`` − 1 of ``approve_out`` / ``reject_out`` (shape (C, P, ≥ stop − band.n)).

    Returns:
        The band after ``stop``, or None once no mass continues under any of the rules.

    The continuing mass lives on one band of S shared by the C rules (their union), so a
    step costs O(C · P · band width).
    """
    cont, lo, first = band.mass, band.lo, band.n + 1
    n_rules, n_p = cont.shape[0], cont.shape[1]
    # Python ints of the band edges, read once (numpy scalars cost a microsecond per use).
    band_lo = (reject_max[:, first:stop + 1].min(axis=0) + 1).tolist()
    band_hi = (approve_min[:, first:stop + 1].max(axis=0) - 1).tolist()
    for i, n in enumerate(range(first, stop + 1)):
        width = cont.shape[2]
        pc = success(n, lo, width)
        new = np.empty((n_rules, n_p, width + 1))
        new[:, :, :width] = cont * (1.0 - pc)
        new[:, :, width] = 0.0
        new[:, :, 1:] += cont * pc
        if n_rules == 1:  # one rule: its band edges are slices (the common, fastest case)
            cut_a = min(max(band_hi[i] + 1 - lo, 0), width + 1)
            cut_r = min(max(band_lo[i] - lo, 0), width + 1)
            approve_out[0, :, i] = new[0, :, cut_a:].sum(axis=1)
            reject_out[0, :, i] = new[0, :, :cut_r].sum(axis=1)
        else:
            a, r = approve_min[:, n], reject_max[:, n]
            s = lo + np.arange(width + 1)
            approving = s[None, :] >= a[:, None]
            rejecting = s[None, :] <= r[:, None]
            approve_out[:, :, i] = np.einsum("cpw,cw->cp", new, approving)
            reject_out[:, :, i] = np.einsum("cpw,cw->cp", new, rejecting)
            new *= ~(approving | rejecting)[:, None, :]
        keep_lo, keep_hi = max(lo, band_lo[i]), min(lo + width, band_hi[i])
        if keep_lo > keep_hi:
            return None
        cont = new[:, :, keep_lo - lo: keep_hi - lo + 1]
        lo = keep_lo
    return Band(stop, lo, cont)


def operating_characteristics(rule: DecisionRule, p: object) -> OperatingCharacteristics:
    """Exact P(approve | p), P(reject | p), P(undecided | p), E[N_π | p] and the law of N_π.

    Args:
        rule: any decision rule (its thresholds per n define the stopping band).
        p: one true capability or an array of them, each in [0, 1].

    Returns:
        OperatingCharacteristics with one entry per p (the forward DP over (n, S), eq:stopping_time).

    Raises:
        InvalidInputError: a capability outside [0, 1] or not a number.
    """
    p = check_probabilities(p)
    th = rule.thresholds()
    big_n = rule.max_rollouts
    approve_pmf, reject_pmf, undecided = (
        x[0] for x in propagate(th.approve_min[None, :], th.reject_max[None, :], p))
    approve = approve_pmf.sum(axis=1)
    reject = reject_pmf.sum(axis=1)
    stop_pmf = approve_pmf + reject_pmf
    stop_pmf[:, big_n] += undecided
    expected_n = stop_pmf @ np.arange(big_n + 1)
    return OperatingCharacteristics(
        p=p,
        approve=approve,
        reject=reject,
        undecided=undecided,
        expected_rollouts=expected_n,
        stopping_time_pmf=stop_pmf,
        approve_by_n=np.cumsum(approve_pmf, axis=1),
    )


def false_approval_rate(rule: DecisionRule) -> float:
    """Frequentist false-approval rate sup_{p < p0} P(approve | p).

    For a rule monotone in S, P(approve | p) is non-decreasing in p (couple the paths:
    a pointwise larger S-path cannot reject earlier and approves whenever the smaller
    one does), and it is a polynomial in p, so the supremum is its value at p0.

    Args:
        rule: any monotone decision rule with a ``p0``.

    Returns:
        P(approve | p0), the supremum over p < p0 (exact, ``operating_characteristics``).
    """
    return float(operating_characteristics(rule, [rule.p0]).approve[0])


def monte_carlo_operating_characteristics(
    rule: DecisionRule,
    p: object,
    replications: int,
    rng: np.random.Generator,
    *,
    evaluate_rule: bool = False,
) -> OperatingCharacteristics:
    """Seeded Monte Carlo estimate of the same quantities, vectorized over replications.

    ``evaluate_rule=True`` calls the rule's own formula on every (n, S) of every path
    instead of its threshold table: an independent check of the lattice, slower.

    Args:
        rule: any decision rule.
        p: the true capabilities, a float or a list in [0, 1].
        replications: simulated campaigns per capability.
        rng: the generator every draw comes from (seeded by the caller: no global RNG).
        evaluate_rule: decide with ``rule.decide`` on every (n, S) instead of the thresholds.

    Returns:
        ``OperatingCharacteristics`` estimated from the simulated campaigns.

    Raises:
        InvalidInputError: a capability outside [0, 1] or ``replications`` < 1.
    """
    p = check_probabilities(p)
    replications = check_count("replications", replications, minimum=1)
    th = rule.thresholds()
    big_n = rule.max_rollouts
    n = np.arange(1, big_n + 1)
    out = {k: np.zeros(p.size) for k in ("approve", "reject", "undecided", "expected")}
    stop_pmf = np.zeros((p.size, big_n + 1))
    approve_by_n = np.zeros((p.size, big_n + 1))
    if evaluate_rule:
        # The rule's own formula at every (S, n) a path can reach, evaluated once; each path reads
        # its decisions from it (the same calls as per path, never the threshold lattice). S > n
        # cannot occur: those cells are filled with S = n and never read.
        reachable = np.minimum(np.arange(big_n + 1)[:, None], n)
        formula = rule.decide_array(reachable, np.broadcast_to(n, reachable.shape))
    for j, pj in enumerate(p):
        s = np.cumsum(rng.random((replications, big_n)) < pj, axis=1)
        if evaluate_rule:
            codes = formula[s, np.arange(big_n)]
        else:
            codes = np.where(s >= th.approve_min[1:], APPROVE_CODE,
                             np.where(s <= th.reject_max[1:], REJECT_CODE, 0))
        decided = codes != 0
        any_decided = decided.any(axis=1)
        first = np.where(any_decided, decided.argmax(axis=1), big_n - 1)
        final = codes[np.arange(replications), first]
        stop = first + 1
        out["approve"][j] = np.mean(final == APPROVE_CODE)
        out["reject"][j] = np.mean(final == REJECT_CODE)
        out["undecided"][j] = np.mean(final == 0)
        out["expected"][j] = stop.mean()
        stop_pmf[j] = np.bincount(stop, minlength=big_n + 1) / replications
        approve_by_n[j] = np.cumsum(np.bincount(stop[final == APPROVE_CODE], minlength=big_n + 1)) / replications
    return OperatingCharacteristics(
        p=p,
        approve=out["approve"],
        reject=out["reject"],
        undecided=out["undecided"],
        expected_rollouts=out["expected"],
        stopping_time_pmf=stop_pmf,
        approve_by_n=approve_by_n,
    )
