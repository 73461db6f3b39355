"""The sim-to-real posterior checked three ways: adaptive quadrature, seeded Monte Carlo of the
model, and its conjugate limits; and its properties."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, special

from clearance.stats.posterior import BetaPrior
from clearance.stats.sim_to_real import sim_to_real


def _by_quad(s_s, n_s, s_r, n_r, p0, c=1.0, d=1.0):
    """The same integrals by scipy's adaptive quadrature (not the Gauss–Legendre rule)."""
    def parts(a):
        a0, b0 = 1 + a * s_s, 1 + a * (n_s - s_s)
        a1, b1 = a0 + s_r, b0 + n_r - s_r
        weight = np.exp((c - 1) * np.log(a) + (d - 1) * np.log1p(-a) + special.betaln(a1, b1) - special.betaln(a0, b0))
        return weight, special.betaincc(a1, b1, p0)

    norm = integrate.quad(lambda a: parts(a)[0], 0, 1, epsabs=0, epsrel=1e-12, limit=200)[0]
    num = integrate.quad(lambda a: parts(a)[0] * parts(a)[1], 0, 1, epsabs=0, epsrel=1e-12, limit=200)[0]
    return num / norm


@pytest.mark.parametrize("case", [(92, 92, 10, 10), (99, 100, 8, 10), (300, 300, 25, 30), (50, 100, 0, 0),
                                  (100, 100, 0, 5), (1000, 1000, 28, 30)])
@pytest.mark.parametrize("discount_prior", [(1.0, 1.0), (0.5, 0.5), (0.5, 3.0), (2.0, 8.0), (100.0, 1.0), (1.0, 100.0)])
def test_the_quadrature_equals_adaptive_quadrature(case, discount_prior):
    got = sim_to_real(*case, 0.95, discount_prior=discount_prior).approval_probability
    assert got == pytest.approx(_by_quad(*case, 0.95, *discount_prior), rel=1e-7, abs=1e-10)


def test_the_posterior_equals_seeded_monte_carlo_of_the_model():
    rng = np.random.default_rng(np.random.SeedSequence(7))
    s_s, n_s, s_r, n_r = 95, 100, 27, 30
    a = rng.random(400_000)
    p = rng.beta(1 + a * s_s, 1 + a * (n_s - s_s))
    w = p ** s_r * (1 - p) ** (n_r - s_r)
    w /= w.sum()
    mc = float(np.sum(w * (p >= 0.95)))
    se = float(np.sqrt(np.sum(w ** 2 * ((p >= 0.95) - mc) ** 2)))
    got = sim_to_real(s_s, n_s, s_r, n_r, 0.95)
    assert abs(got.approval_probability - mc) < 4 * se
    assert got.discount_mean == pytest.approx(float(np.sum(w * a)), abs=5e-3)


def test_its_limits_are_the_conjugate_posteriors():
    # A discount all but known to be 1 (Beta(100, 1)): nearly every simulated rollout counts as a real one.
    pooled = sim_to_real(90, 95, 9, 10, 0.9, discount_prior=(100, 1.0)).approval_probability
    assert pooled == pytest.approx(float(special.betaincc(1 + 99, 1 + 6, 0.9)), rel=2e-2)
    # No simulated evidence: the real trials alone, whatever the discount.
    none = sim_to_real(0, 0, 28, 30, 0.9, prior=BetaPrior(2, 1)).approval_probability
    assert none == pytest.approx(float(special.betaincc(2 + 28, 1 + 2, 0.9)), rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(n_s=st.integers(0, 500), frac=st.floats(0.5, 1.0), n_r=st.integers(1, 60), p0=st.floats(0.5, 0.99))
def test_more_real_successes_never_lower_approval(n_s, frac, n_r, p0):
    s_s = int(round(frac * n_s))
    qs = [sim_to_real(s_s, n_s, s, n_r, p0).approval_probability for s in range(n_r + 1)]
    assert all(0.0 <= q <= 1.0 for q in qs)
    assert all(b >= a - 1e-12 for a, b in zip(qs, qs[1:]))
    r = sim_to_real(s_s, n_s, n_r // 2, n_r, p0)
    assert r.approval_probability + r.false_approval_risk == pytest.approx(1.0, abs=1e-12)
    assert 0.0 <= r.discount_mean <= 1.0


def test_a_discount_prior_beyond_its_range_is_refused():
    from clearance.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="≤ 100"):
        sim_to_real(9, 10, 1, 1, 0.9, discount_prior=(1e3, 1.0))


def test_real_failures_the_simulator_never_shows_lower_the_discount():
    agree = sim_to_real(300, 300, 30, 30, 0.95)
    disagree = sim_to_real(300, 300, 24, 30, 0.95)
    assert disagree.discount_mean < agree.discount_mean
    assert disagree.approval_probability < 0.05 < 0.95 < agree.approval_probability
