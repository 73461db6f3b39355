"""G given a bin of one parameter (``conditions.Binned``), checked two ways: the distribution
function found from the quantile function against each law's closed form, and seeded draws of
a bin against the truncated law (Kolmogorov–Smirnov), every draw inside its bin."""

import math

import numpy as np
import pytest
from scipy import stats

from clearance.conditions import ConditionDistribution, Fixed, LogUniform, Normal, TruncatedNormal, Uniform
from clearance.conditions.binned import Binned, distribution_function
from clearance.errors import ConfigError

LAWS = {
    "uniform": (Uniform(2.0, 10.0), stats.uniform(2.0, 8.0), (4.0, 8.0)),
    "normal": (Normal(1.0, 2.0), stats.norm(1.0, 2.0), (-1.0, 0.5, 3.0)),
    "loguniform": (LogUniform(0.1, 10.0), stats.loguniform(0.1, 10.0), (0.5, 2.0)),
    "truncnormal": (TruncatedNormal(0.0, 1.0, -1.0, 2.0), stats.truncnorm(-1.0, 2.0), (0.0, 1.5)),
}


@pytest.mark.parametrize("law", sorted(LAWS))
def test_the_distribution_function_is_the_closed_form(law):
    marginal, closed, edges = LAWS[law]
    for x in edges:
        assert distribution_function(marginal, x) == pytest.approx(closed.cdf(x), abs=1e-12)


@pytest.mark.parametrize("law", sorted(LAWS))
def test_a_bins_draws_are_the_truncated_law(law):
    marginal, closed, edges = LAWS[law]
    g = ConditionDistribution("g", {"x": marginal, "other": Uniform(0.0, 1.0)})
    view = Binned.of(g, "x", edges)
    rng = np.random.default_rng(np.random.SeedSequence(7))
    cuts = [-math.inf, *edges, math.inf]
    for k in range(len(edges) + 1):
        draws = np.array([view.sample_in(k, rng)["x"] for _ in range(800)])
        lo, hi = cuts[k], cuts[k + 1]
        assert np.all((draws >= lo) & (draws < hi)), (k, draws.min(), draws.max())
        f_lo, f_hi = closed.cdf(lo), closed.cdf(hi)
        p = stats.kstest(draws, lambda x, a=f_lo, b=f_hi: (closed.cdf(x) - a) / (b - a)).pvalue
        assert p > 1e-3, (law, k, p)
    # Its weights are G's probabilities of the bins, and the other parameters are G's own.
    masses = [hi - lo for lo, hi in view.bounds]
    assert masses == pytest.approx(np.diff([closed.cdf(c) for c in cuts]), abs=1e-12)
    assert view.describe() == g.describe()


def test_a_draw_rounded_onto_its_bins_upper_edge_stays_in_its_bin():
    # Bin [0, 1/3) of U(0, 1): F(1/3) rounds, and F⁻¹ of a u just below it may round up to 1/3.
    view = Binned.of(ConditionDistribution("g", {"x": Uniform(0.0, 1.0)}), "x", (1 / 3,))

    class Top:
        @staticmethod
        def uniform():
            return math.nextafter(1.0, 0.0)

    assert view.sample_in(0, Top())["x"] < 1 / 3  # type: ignore[arg-type]


def test_refusals():
    g = ConditionDistribution("g", {"x": Uniform(0.0, 1.0), "c": Fixed(3.0)})
    with pytest.raises(ConfigError, match="positive probability"):
        Binned.of(g, "x", (2.0,))  # G never reaches x ≥ 2
    with pytest.raises(ConfigError, match="positive probability"):
        Binned.of(g, "c", (2.0, 5.0))  # a fixed parameter lies in one bin only
    with pytest.raises(ConfigError, match="a parameter of G"):
        Binned.of(g, "y", (0.5,))
    with pytest.raises(ConfigError, match="a regime in 0…1"):
        Binned.of(g, "x", (0.5,)).sample_in(2, np.random.default_rng(0))
