"""The hierarchical regime posterior checked three ways — a grid 20 times finer, the conjugate
limit κ → ∞, seeded Monte Carlo of the model — and by properties."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

from clearance.errors import InvalidInputError
from clearance.stats.hierarchical import KAPPA_RANGE, RegimeRule, regime_posterior


def _cases(count, seed):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        k = int(rng.integers(1, 6))
        n = rng.integers(5, 300, k)
        yield [int(rng.binomial(m, rng.uniform(0.85, 1.0))) for m in n], [int(m) for m in n]


def test_the_grid_agrees_with_one_twenty_times_finer():
    for s, n in [*_cases(10, 1), ([300], [300]), ([25, 24, 25, 25], [25] * 4), ([99, 99, 99, 85], [100] * 4)]:
        coarse, fine = regime_posterior(s, n, 0.95), regime_posterior(s, n, 0.95, nodes=(48, 30))
        assert abs(coarse.all_fit - fine.all_fit) < 1e-6, (s, n)
        assert max(abs(a - b) for a, b in zip(coarse.fit, fine.fit)) < 1e-5


def test_with_kappa_near_infinity_it_is_the_pooled_conjugate_posterior():
    s, n = [48, 29, 95], [50, 30, 100]
    pooled = float(special.betaincc(1 + sum(s), 1 + sum(n) - sum(s), 0.9))
    got = regime_posterior(s, n, 0.9, kappa_range=(1e8, 1.0001e8), nodes=(48, 4))
    assert got.all_fit == pytest.approx(pooled, abs=2e-3)
    assert got.fit[0] == pytest.approx(pooled, abs=2e-3)


def test_it_equals_seeded_monte_carlo_of_the_model():
    rng = np.random.default_rng(np.random.SeedSequence(11))
    s, n, p0 = np.array([18, 27]), np.array([20, 30]), 0.85
    m = 1_000_000
    mu = rng.random(m)
    kappa = np.exp(rng.uniform(np.log(KAPPA_RANGE[0]), np.log(KAPPA_RANGE[1]), m))
    p = np.clip(rng.beta(mu[:, None] * kappa[:, None], (1 - mu[:, None]) * kappa[:, None], (m, 2)), 1e-300, 1 - 1e-16)
    log_w = np.sum(s * np.log(p) + (n - s) * np.log1p(-p), axis=1)
    w = np.exp(log_w - log_w.max())
    w /= w.sum()
    hit = np.all(p >= p0, axis=1).astype(float)
    mc = float(np.sum(w * hit))
    se = float(np.sqrt(np.sum(w ** 2 * (hit - mc) ** 2)))
    got = regime_posterior(s.tolist(), n.tolist(), p0)
    assert abs(got.all_fit - mc) < 4 * se + 1e-3, (got.all_fit, mc, se)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 80), st.integers(0, 8)), min_size=1, max_size=5), st.integers(0, 4))
def test_a_failure_never_makes_its_regime_likelier_fit(counts, which):
    """Of the regime that failed: P(every regime fit) itself need not fall — a failure in a good
    regime makes the regimes look more alike and pools a bad one up (partial pooling), by ~10⁻⁸
    here — but never above the least fit regime's probability."""
    s = [a for a, _ in counts]
    n = [a + f for a, f in counts]
    which %= len(counts)
    base = regime_posterior(s, n, 0.9)
    worse = regime_posterior(s, [t + (i == which) for i, t in enumerate(n)], 0.9)
    assert worse.fit[which] <= base.fit[which] + 1e-9
    assert worse.all_fit <= min(worse.fit) + 1e-9
    assert base.all_fit <= min(base.fit) + 1e-9
    assert 0.0 <= base.all_fit <= 1.0


def test_the_rule_approves_only_when_every_regime_is_fit():
    rule = RegimeRule(max_rollouts=400)
    assert rule.decide([99, 99, 99, 85], [100] * 4)[0].value == "reject"
    decision, post = rule.decide([100, 99, 100, 100], [100] * 4)
    assert decision.value == "approve" and post.all_fit >= 0.95
    assert RegimeRule(look_every=10, min_rollouts=30).decide([20, 15], [20, 15])[0].value == "continue"  # no look at 35
    with pytest.raises(InvalidInputError, match="tau-reject"):
        RegimeRule(tau_accept=0.5, tau_reject=0.6)
    with pytest.raises(InvalidInputError, match="each of"):
        regime_posterior([], [], 0.9)


def test_the_intra_class_correlation_recovers_a_beta_binomials_from_seeded_draws():
    """Scenarios with p_s ~ Beta(μκ, (1 − μ)κ) have intra-class correlation 1 / (κ + 1)."""
    from clearance.stats.hierarchical import overdispersion

    rng = np.random.default_rng(2026)
    for kappa in (5.0, 20.0, 100.0):
        p = rng.beta(0.9 * kappa, 0.1 * kappa, 2000)
        n = np.full(2000, 25)
        got = overdispersion(rng.binomial(n, p).tolist(), n.tolist())
        assert got.icc == pytest.approx(1 / (kappa + 1), rel=0.2)
        assert got.design_effect == pytest.approx(1 + 24 / (kappa + 1), rel=0.2)
        assert got.effective_rollouts == pytest.approx(50_000 / got.design_effect)


def test_the_homogeneity_test_is_pearsons_chi_square_of_the_table():
    from scipy.stats import chi2_contingency

    from clearance.stats.hierarchical import overdispersion

    s, n = [40, 35, 48, 20], [50, 50, 50, 30]
    table = np.array([s, [b - a for a, b in zip(s, n)]])
    assert overdispersion(s, n).p_value == pytest.approx(chi2_contingency(table, correction=False).pvalue, rel=1e-9)


@given(st.lists(st.integers(1, 60), min_size=2, max_size=6), st.floats(0.0, 1.0))
@settings(max_examples=60, deadline=None)
def test_identical_groups_have_no_design_effect(sizes, share):
    from clearance.stats.hierarchical import overdispersion

    size = sizes[0]
    got = overdispersion([round(share * size)] * len(sizes), [size] * len(sizes))
    assert (got.icc, got.design_effect, got.effective_rollouts) == (0.0, 1.0, float(size * len(sizes)))
