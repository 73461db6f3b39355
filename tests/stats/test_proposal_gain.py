"""What a proposal over ζ can gain (``stats/proposal_gain.py``): Hölder's bound from the re-fail rate,
the maximum-likelihood value from re-run counts, checked against laws of p(ζ) whose gain is exact."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clearance.errors import InvalidInputError
from clearance.stats.proposal_gain import best_gain, proposal_gain, upper_bound


def test_where_every_zeta_fails_alike_no_proposal_gains():
    assert best_gain([0.006], [1.0]) == pytest.approx(1.0)
    assert upper_bound(0.006, 0.006) == pytest.approx(1.0)


def test_the_best_gain_of_a_two_point_law_is_its_closed_form():
    # p(ζ) = 0.1 on 5 % of G, 0 elsewhere: E√p = 0.05·√0.1, so gain* = p(1 − p) / ((E√p)² − p²).
    p = 0.005
    assert best_gain([0.1, 0.0], [0.05, 0.95]) == pytest.approx(p * (1 - p) / (0.05 ** 2 * 0.1 - p * p))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(1e-4, 1.0), st.floats(0.01, 1.0)), min_size=1, max_size=8))
def test_hoelders_bound_holds_for_every_law(points):
    # The gain computed here in 50-digit arithmetic (not by best_gain, which is capped by the bound).
    import mpmath

    mpmath.mp.dps = 50
    values, weights = zip(*points)
    total = mpmath.fsum(mpmath.mpf(x) for x in weights)
    w = [mpmath.mpf(x) / total for x in weights]
    v = [mpmath.mpf(x) for x in values]
    p = mpmath.fsum(a * b for a, b in zip(w, v))
    if not 0 < p < 1:
        return
    excess = mpmath.fsum(a * mpmath.sqrt(b) for a, b in zip(w, v)) ** 2 - p * p
    s = mpmath.fsum(a * b * b for a, b in zip(w, v)) / p
    if excess <= 0 or s >= 1:
        return
    gain, bound = p * (1 - p) / excess, (1 - p) * s / (p * (1 - s))
    assert gain <= bound * (1 + mpmath.mpf(10) ** -30)
    assert float(gain) == pytest.approx(best_gain(values, weights), rel=1e-6) or float(excess) < 1e-12


def _rerun_counts(rng, c: float, e: float, failures: int, reruns: int) -> np.ndarray:
    """Failures of ζ ~ U(0, 1) with p(ζ) = c ζ^e (size-biased draws), each re-run with fresh nuisance."""
    zeta = rng.uniform(size=4_000_000)
    failed = zeta[rng.uniform(size=zeta.size) < c * zeta ** e][:failures]
    return rng.binomial(reruns, c * failed ** e)


@pytest.mark.parametrize(("c", "e"), [(0.5, 8.0), (0.05, 2.0)])
def test_from_seeded_reruns_the_bound_covers_and_the_ml_value_is_near_the_exact_gain(c, e):
    zeta = (np.arange(200_000) + 0.5) / 200_000
    exact = best_gain(c * zeta ** e, np.full(len(zeta), 1 / len(zeta)))
    p = c / (e + 1)
    got = proposal_gain(p, _rerun_counts(np.random.default_rng(7), c, e, 400, 20).tolist(), 20)
    s = c * (e + 1) / (2 * e + 1)  # E[p²] / E[p] of this law
    assert got.refail_rate == pytest.approx(s, rel=0.15)
    assert got.upper_bound_high >= exact and got.upper_bound >= 0.85 * exact
    assert exact / 1.6 <= got.ml_gain <= 1.6 * exact


def test_where_nothing_helps_it_says_about_one():
    counts = np.random.default_rng(3).binomial(20, 0.006, 60)  # p(ζ) = 0.006 for every ζ
    got = proposal_gain(0.006, counts.tolist(), 20)
    assert got.upper_bound < 2.5 and got.ml_gain < 2.5


def test_failures_found_by_a_proposal_count_by_their_weights():
    # Two failures, one drawn where q oversampled 9×: weighted, s is the other's rate.
    got = proposal_gain(0.01, [20, 0], 20, weights=[0.0, 1.0])
    assert got.refail_rate == 0.0 and got.upper_bound == 1.0
    assert math.isinf(proposal_gain(0.01, [20, 20], 20).upper_bound)  # every re-run fails: ζ decides


@pytest.mark.parametrize(("p", "counts", "reruns", "weights"), [
    (0.0, [1], 10, None), (1.0, [1], 10, None), (0.01, [], 10, None), (0.01, [11], 10, None),
    (0.01, [1, 2], 10, [1.0]), (0.01, [1], 0, None), (0.01, [1.5], 10, None), (0.01, [1], 10, [-1.0]),
])
def test_bad_input_is_refused(p, counts, reruns, weights):
    with pytest.raises(InvalidInputError):
        proposal_gain(p, counts, reruns, weights)
