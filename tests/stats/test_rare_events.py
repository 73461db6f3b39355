"""Rare-event statistics: importance sampling vs closed forms, cross-entropy stages, Sobol' indices."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from clearance.stats.cross_entropy import cross_entropy_update
from clearance.stats.rare_events import MIN_FAILURES, importance_sampling_estimate, rollouts_for_relative_error
from clearance.stats.sensitivity import sobol_from_design


def test_importance_sampling_matches_a_gaussian_tail():
    # P(X > 3), X ~ N(0, 1), from the proposal N(3, 1): closed form vs the seeded estimate.
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 1.0, 4000)
    log_w = norm.logpdf(x) - norm.logpdf(x, loc=3.0)
    e = importance_sampling_estimate(x > 3, log_w, confidence=0.99)
    truth = norm.sf(3)
    assert e.confidence_interval[0] <= truth <= e.confidence_interval[1]
    assert abs(e.estimate - truth) / truth < 0.1  # relative standard error ≈ 3 %
    # Plain sampling would need (1 − p)/(p · rse²) rollouts for this error: far more than 4,000.
    assert e.plain_rollouts_for_same_error > 50 * 4000


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 300), st.integers(1, 300))
def test_with_unit_weights_it_is_plain_monte_carlo(failures, successes):
    n = failures + successes
    e = importance_sampling_estimate(np.r_[np.ones(failures), np.zeros(successes)].astype(bool), np.zeros(n))
    if failures < MIN_FAILURES:
        assert e.estimate is None and e.refusal is not None if failures else e.estimate is None
        return
    p = failures / n
    assert e.estimate == p
    assert math.isclose(e.standard_error, math.sqrt(p * (1 - p) / (n - 1)), rel_tol=1e-12)
    assert math.isclose(e.plain_rollouts_for_same_error, n - 1, rel_tol=1e-9)


def test_one_dominant_weight_is_refused_not_reported():
    failed = np.zeros(1000, bool)
    failed[:12] = True
    log_w = np.zeros(1000)
    log_w[0] = 8.0  # one failure carries ~99.6 % of the sum
    e = importance_sampling_estimate(failed, log_w)
    assert e.estimate is None and "failure region" in e.refusal


def test_plain_rollouts_for_a_relative_error():
    assert math.isclose(rollouts_for_relative_error(0.006, 0.2), 0.994 / (0.006 * 0.04))


def test_a_cross_entropy_stage_moves_toward_failure_and_keeps_ten_elites():
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, (50, 2))
    margins = 0.9 - x[:, 0]  # fails where x0 > 0.9
    s = cross_entropy_update(x, margins, np.full(2, 0.5), np.full(2, 0.29), rarity=0.01, shift_z=0.0)
    assert s.elites >= 10 and s.level >= 0
    assert s.mean[0] > 0.7 and s.std[0] < 0.29


def test_sobol_indices_of_a_linear_function_match_the_closed_form():
    # f = x0 + ½ x1, uniforms: V_i = c_i²/12, so S = (1, ¼)/(1 + ¼) = (0.8, 0.2), and S_T = S.
    rng = np.random.default_rng(2)
    a, b = rng.uniform(size=(2, 2, 4096))
    f = lambda x: x[0] + 0.5 * x[1]  # noqa: E731
    ab = np.stack([np.where(np.arange(2)[:, None] == i, b, a) for i in range(2)])
    s = sobol_from_design(f(a), f(b), np.stack([f(p) for p in ab]), rng, resamples=200)
    assert np.allclose(s.first, [0.8, 0.2], atol=0.05) and np.allclose(s.total, [0.8, 0.2], atol=0.05)
    assert all(lo <= t <= hi for (lo, hi), t in zip(s.first_interval, [0.8, 0.2]))
