"""The tilted uniform law of the sequential sampler, checked against numerical integration and by
properties: its partition, mean and variance; the inverse transform; the per-bin path ratio; the
defensive weight's bound; the cross-entropy update."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy import integrate

from clearance.stats import tilted_uniform as tu

THETAS = st.floats(-8.0, 8.0, allow_nan=False)


@pytest.mark.parametrize("theta", [-6.0, -1.0, -1e-5, 0.0, 3e-5, 0.3, 2.5, 7.0])
def test_partition_mean_and_variance_are_the_integrals(theta):
    z = integrate.quad(lambda u: math.exp(theta * u), -1, 1)[0]
    m = integrate.quad(lambda u: u * math.exp(theta * u), -1, 1)[0] / z
    v = integrate.quad(lambda u: (u - m) ** 2 * math.exp(theta * u), -1, 1)[0] / z
    assert tu.log_partition(theta) == pytest.approx(math.log(z), rel=1e-12, abs=1e-12)
    assert tu.mean(theta) == pytest.approx(m, rel=1e-9, abs=1e-12)
    assert tu.variance(theta) == pytest.approx(v, rel=1e-7)


@settings(max_examples=200, deadline=None)
@given(THETAS, st.floats(0.0, 1.0, exclude_max=True))
@example(0.306640625, 0.0)  # found by Hypothesis: the division rounded a last bit below −1
@example(-0.3, 0.9999999999999999)
@example(8.067331246312398e-12, 0.0)  # and a tiny θ, where log(e^{−2θ}) lost five digits
def test_the_inverse_transform_is_the_cdfs_inverse(theta, v):
    u = tu.sample(theta, v)
    assert -1.0 <= u <= 1.0
    if abs(theta) > 1e-9:  # F(u) = (e^{θu} − e^{−θ}) / (e^{θ} − e^{−θ})
        f = math.expm1(theta * (u + 1)) / math.expm1(2 * theta)
        assert f == pytest.approx(v, abs=1e-9)
    else:
        assert u == pytest.approx(2 * v - 1)


def test_draws_have_the_laws_mean_by_seeded_monte_carlo():
    rng = np.random.default_rng(5)
    for theta in (-2.0, 0.4, 1.0):
        u = np.array([tu.sample(theta, v) for v in rng.random(40_000)])
        assert abs(u.mean() - tu.mean(theta)) < 4 * math.sqrt(tu.variance(theta) / len(u))


@settings(max_examples=100, deadline=None)
@given(st.floats(-0.95, 0.95))
def test_solve_mean_inverts_the_mean(m):
    theta = tu.solve_mean(m, limit=50.0)
    assert tu.mean(theta) == pytest.approx(m, abs=1e-9)
    assert abs(tu.solve_mean(m, limit=0.5)) <= 0.5


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 2), st.floats(-1, 1)), min_size=1, max_size=40),
       st.lists(THETAS, min_size=3, max_size=3))
def test_the_path_ratio_from_bin_counts_and_sums_is_the_sum_over_draws(draws, thetas):
    direct = sum(tu.log_ratio(thetas[b], u) for b, u in draws)
    counts = [sum(1 for b, _ in draws if b == k) for k in range(3)]
    sums = [sum(u for b, u in draws if b == k) for k in range(3)]
    assert tu.path_log_ratio(counts, sums, thetas) == pytest.approx(direct, abs=1e-9 * (1 + abs(direct)))


@given(st.floats(-800, 800), st.floats(0.01, 0.99))
def test_a_defensive_weight_never_exceeds_one_over_the_share(ratio, share):
    w = tu.defensive_log_weight(ratio, share)
    assert w <= -math.log(share) + 1e-12
    if ratio < 700:  # beyond, e^{ratio} overflows the direct form (logaddexp does not)
        assert w == pytest.approx(-math.log(share + (1 - share) * math.exp(ratio)), rel=1e-9, abs=1e-12)


def test_the_cross_entropy_update_matches_the_elites_mean_draw():
    rng = np.random.default_rng(1)
    counts = rng.integers(50, 100, size=(30, 2, 3)).astype(float)
    sums = counts * 0.3 + rng.normal(0, 1, size=counts.shape)
    weights = np.where(np.arange(30) < 10, 2.0, 0.0)
    got = tu.cross_entropy_tilts(counts, sums, weights, prior=0.0, limit=10.0)
    for d in range(2):
        for b in range(3):
            mean_draw = sums[:10, d, b].sum() / counts[:10, d, b].sum()
            assert tu.mean(got[d, b]) == pytest.approx(mean_draw, abs=1e-9)
    shrunk = tu.cross_entropy_tilts(counts, sums, weights, prior=1e6, limit=10.0)
    assert np.abs(shrunk).max() < 1e-2  # a bin the elite barely visits stays near the untilted law
