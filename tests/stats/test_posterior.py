import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from clearance.errors import InvalidInputError
from clearance.stats import BetaPrior, approval_probability, false_approval_risk


def test_uniform_prior_all_successes_closed_form():
    # Closed form: with a Beta(1, 1) prior and S = n, q_n = 1 − p0^(n+1).
    for n in (0, 1, 10, 30, 100, 1000):
        for p0 in (0.5, 0.9, 0.95, 0.99):
            assert approval_probability(n, n, p0) == pytest.approx(1 - p0 ** (n + 1), rel=1e-12)


def test_against_scipy_beta_sf():
    # Independent reference: scipy.stats.beta.sf (a different code path from betaincc).
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(0, 300))
        s = int(rng.integers(0, n + 1))
        a0, b0 = rng.uniform(0.1, 5, size=2)
        p0 = rng.uniform(0.01, 0.99)
        ref = sps.beta.sf(p0, a0 + s, b0 + n - s)
        assert approval_probability(s, n, p0, BetaPrior(a0, b0)) == pytest.approx(ref, rel=1e-9, abs=1e-300)


def test_tail_accuracy_risk_is_not_one_minus_q():
    # 2000 safe rollouts: risk = 0.95^2001 ≈ 1.4e-45, which 1 − q would round to 0.
    risk = false_approval_risk(2000, 2000, 0.95)
    assert risk == pytest.approx(0.95**2001, rel=1e-9)
    assert risk > 0
    # And the other tail: many failures, q tiny but representable.
    q = approval_probability(0, 2000, 0.05)
    assert q == pytest.approx(0.95**2001, rel=1e-9)


def test_posterior_moments_and_interval():
    post = BetaPrior(2, 3).update(successes=40, trials=50)
    a, b = 42, 13
    assert post.alpha == a and post.beta == b
    assert post.mean == pytest.approx(a / (a + b))
    assert post.variance == pytest.approx(sps.beta.var(a, b))
    lo, hi = post.credible_interval(0.95)
    assert lo == pytest.approx(sps.beta.ppf(0.025, a, b))
    assert hi == pytest.approx(sps.beta.ppf(0.975, a, b))
    grid = np.linspace(0.01, 0.99, 7)
    np.testing.assert_allclose(post.pdf(grid), sps.beta.pdf(grid, a, b), rtol=1e-10)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"alpha": 0}, "expected prior alpha to be a finite number > 0, got 0"),
        ({"beta": -1}, "expected prior beta to be a finite number > 0, got -1"),
        ({"alpha": math.inf}, "expected prior alpha to be a finite number > 0, got inf"),
        ({"alpha": math.nan}, "expected prior alpha to be a finite number > 0, got nan"),
    ],
)
def test_bad_prior(kwargs, message):
    with pytest.raises(InvalidInputError, match=re.escape(message)):
        BetaPrior(**kwargs)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((5, 4, 0.95), "expected successes ≤ trials = 4, got 5"),
        ((-1, 4, 0.95), "expected successes to be an integer ≥ 0, got -1"),
        ((2.5, 4, 0.95), "expected successes to be an integer ≥ 0, got 2.5"),
        ((True, 4, 0.95), "expected successes to be an integer ≥ 0, got True"),
        ((1, 4, 1.0), "expected p0 in (0, 1), got 1.0"),
        ((1, 4, 0.0), "expected p0 in (0, 1), got 0.0"),
    ],
)
def test_bad_counts(args, message):
    with pytest.raises(InvalidInputError, match=re.escape(message)):
        approval_probability(*args)


def test_numpy_integers_accepted():
    # pingouin's trap: isinstance(k, int) rejects np.int64.
    assert approval_probability(np.int64(30), np.int64(30), 0.95) == approval_probability(30, 30, 0.95)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 400), data=st.data(), p0=st.floats(0.01, 0.99))
def test_q_monotone_in_successes(n, data, p0):
    s = data.draw(st.integers(0, n - 1))
    assert approval_probability(s + 1, n, p0) >= approval_probability(s, n, p0)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(0, 400), data=st.data(), p0=st.floats(0.01, 0.98), dp=st.floats(1e-4, 0.01))
def test_q_monotone_decreasing_in_p0(n, data, p0, dp):
    s = data.draw(st.integers(0, n))
    assert approval_probability(s, n, p0 + dp) <= approval_probability(s, n, p0)


@settings(max_examples=100, deadline=None)
@given(outcomes=st.lists(st.booleans(), min_size=0, max_size=200), seed=st.integers(0, 2**32 - 1))
def test_posterior_independent_of_order(outcomes, seed):
    # The conjugate update one outcome at a time, in any order, equals the batch update.
    perm = np.random.default_rng(seed).permutation(len(outcomes))
    prior = BetaPrior(1.5, 0.5)
    a, b = prior.alpha, prior.beta
    for i in perm:
        a, b = (a + 1, b) if outcomes[i] else (a, b + 1)
    post = prior.update(sum(outcomes), len(outcomes))
    assert (post.alpha, post.beta) == (a, b)


@settings(max_examples=100, deadline=None)
@given(n=st.integers(0, 500), data=st.data(), p0=st.floats(0.01, 0.99))
def test_q_plus_risk_is_one(n, data, p0):
    s = data.draw(st.integers(0, n))
    assert approval_probability(s, n, p0) + false_approval_risk(s, n, p0) == pytest.approx(1.0, abs=1e-12)
