import numpy as np
import pytest
from scipy import stats as sps

from clearance.stats.conditional import binned_capability
from clearance.stats.ranking import probability_best
from clearance.stats.reweighting import importance_reweight


def test_probability_best_matches_monte_carlo():
    # Independent method: seeded Monte Carlo of the argmax of posterior draws.
    a = np.array([96.0, 90.0, 99.0, 40.0])
    b = np.array([6.0, 12.0, 3.0, 60.0])
    exact = probability_best(a, b)
    rng = np.random.default_rng(5)
    draws = rng.beta(a, b, size=(200_000, 4))
    mc = np.bincount(draws.argmax(axis=1), minlength=4) / 200_000
    assert exact.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(exact, mc, atol=4 * np.sqrt(0.25 / 200_000))


def test_probability_best_two_closed_form():
    # P(p1 > p2) for Beta(2,1) vs Beta(1,1) is 2/3.
    assert probability_best(np.array([2.0, 1.0]), np.array([1.0, 1.0]))[0] == pytest.approx(2 / 3, abs=1e-6)


def test_reweighting_recovers_a_known_shift():
    # Source: w ~ U(0, 8); P(safe | w) = 1 − w/10. Target U(4, 8): P(safe) = 1 − 0.6 = 0.4.
    rng = np.random.default_rng(0)
    w = rng.uniform(0, 8, 20_000)
    y = rng.random(20_000) < 1 - w / 10
    ls = sps.uniform(0, 8).logpdf(w)
    with np.errstate(divide="ignore"):
        lt = sps.uniform(4, 4).logpdf(w)
    est = importance_reweight(y, ls, lt)
    assert est.estimate == pytest.approx(1 - 6 / 10, abs=0.02)
    assert 9000 < est.effective_sample_size < 11000
    assert est.warning is None and est.zero_weight_fraction == pytest.approx(0.5, abs=0.02)
    uncovered = importance_reweight(y, ls, lt, uncovered=("w",))
    assert "where the rollouts never went (w)" in uncovered.warning


def test_reweighting_warns_on_small_ess():
    y = np.array([1, 0, 1, 1.0])
    est = importance_reweight(y, np.zeros(4), np.array([0.0, 5.0, 0.0, 0.0]))
    assert est.effective_sample_size < 2 and "unreliable" in est.warning


def test_binned_capability_counts():
    v = np.array([0.0, 0.1, 0.2, 0.9, 1.0])
    y = np.array([1, 1, 0, 1, 1], dtype=bool)
    rows = binned_capability(v, y, 2, 0.95)
    assert [r["n"] for r in rows] == [3, 2] and [r["successes"] for r in rows] == [2, 2]
