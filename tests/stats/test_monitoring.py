"""The monitor's CUSUM: exact run lengths checked by a dense solve and by seeded Monte Carlo,
and the design's promises (ARL₀ met, threshold minimal) as properties."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clearance.errors import InvalidInputError
from clearance.stats.monitoring import CusumDesign, design_cusum, run_length_moments


def _dense_moments(d: CusumDesign, p: float) -> tuple[np.ndarray, np.ndarray]:
    """The same chain written as a dense matrix, solved by numpy (an independent construction)."""
    h = d.threshold
    q = np.zeros((h, h))
    for s in range(h):
        q[s, max(s - d.down, 0)] += p
        if s + d.up < h:
            q[s, s + d.up] += 1 - p
    a = np.eye(h) - q
    mean = np.linalg.solve(a, np.ones(h))
    return mean, np.linalg.solve(a, 1 + 2 * q @ mean)


@pytest.mark.parametrize("d", [CusumDesign(0.95, 0.92, 3, 44, 203, 1000), CusumDesign(0.6, 0.5, 9, 11, 121, 500),
                               CusumDesign(0.99, 0.96, 1, 45, 130, 5000), CusumDesign(0.9, 0.8, 2, 3, 7, 10)])
@pytest.mark.parametrize("where", [0.0, 1.0, 2.0])
def test_banded_run_lengths_equal_a_dense_solve(d, where):
    p = d.in_control - where * (d.in_control - d.degraded)  # in control, degraded, worse
    mean, second = run_length_moments(d, p)
    dense_mean, dense_second = _dense_moments(d, p)
    np.testing.assert_allclose(mean, dense_mean, rtol=1e-7)  # ARLs up to 10⁸: the system is ill-conditioned
    np.testing.assert_allclose(second, dense_second, rtol=1e-6)


def _simulated_run_lengths(d: CusumDesign, p: float, streams: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    state = np.zeros(streams, dtype=np.int64)
    length = np.zeros(streams, dtype=np.int64)
    alive = np.ones(streams, dtype=bool)
    while alive.any():
        safe = rng.random(alive.sum()) < p
        s = state[alive]
        state[alive] = np.where(safe, np.maximum(s - d.down, 0), s + d.up)
        length[alive] += 1
        alive &= state < d.threshold
    return length


@pytest.mark.parametrize("p", [0.95, 0.92])
def test_exact_run_lengths_match_seeded_monte_carlo(p):
    d = design_cusum(0.95, 0.92, 500)
    runs = _simulated_run_lengths(d, p, 3000, seed=11)
    se = runs.std() / np.sqrt(len(runs))
    assert abs(runs.mean() - d.average_run_length(p)) < 4 * se
    assert abs(runs.std() - d.run_length_sd(p)) < 0.1 * d.run_length_sd(p)


@settings(max_examples=25, deadline=None)
@given(p_in=st.floats(0.6, 0.995), shift=st.floats(0.01, 0.2), arl=st.floats(20, 3000))
def test_a_design_meets_its_false_alarm_run_length_with_the_smallest_threshold(p_in, shift, arl):
    degraded = p_in - shift * (1 - p_in) - 0.005
    if degraded <= 0.01:
        return
    d = design_cusum(p_in, degraded, arl)
    assert d.arl_in_control >= arl
    smaller = CusumDesign(d.in_control, d.degraded, d.down, d.up, d.threshold - 1, arl) if d.threshold > 1 else None
    assert smaller is None or smaller.arl_in_control < arl
    # Detecting is faster the worse the controller, and faster than a false alarm.
    assert d.detection_delay < d.arl_in_control
    assert d.average_run_length(max(degraded - 0.05, 0.01)) <= d.detection_delay


def test_the_design_improves_on_pages_tuning_only_where_exactly_better():
    d = design_cusum(0.95, 0.92, 1000)
    from clearance.stats.monitoring import _smallest_threshold, _steps

    down, up = _steps(0.95, 0.92, 0.01)
    page = _smallest_threshold(0.95, 0.92, down, up, 1000)
    assert d.detection_delay <= page.detection_delay


@pytest.mark.parametrize("args, fragment", [((0.9, 0.95, 100), "below the in-control"),
                                            ((0.95, 0.9, 0.5), "of 1 … 1e+09 episodes"),
                                            ((1.0, 0.9, 100), "in (0, 1)"),
                                            ((0.95, 0.9, float("inf")), "finite")])
def test_bad_designs_are_refused(args, fragment):
    with pytest.raises(InvalidInputError, match=re.escape(fragment)):
        design_cusum(*args)


def test_run_lengths_beyond_what_the_solve_resolves_read_as_infinite():
    d = CusumDesign(0.95, 0.92, 3, 44, 5000, 1)
    assert d.arl_in_control == float("inf") and d.run_length_sd(0.95) == float("inf")
    assert np.isfinite(d.average_run_length(0.85))


def test_a_huge_required_arl_is_refused_and_a_large_one_designed():
    with pytest.raises(InvalidInputError, match="1e\\+09"):
        design_cusum(0.95, 0.92, 1e10)
    d = design_cusum(0.95, 0.92, 1e9)
    assert 1e9 <= d.arl_in_control < float("inf")
