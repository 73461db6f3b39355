"""The seed tree's first uniforms computed on arrays are numpy's own, bit for bit: SeedSequence's
mixing, PCG64's seeding and its first double, for any master seed, rollout index and child."""

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from clearance._spawned import first_uniforms
from clearance.domains.calibration import NOISE_CHILD, bernoulli_outcomes


def _numpy(master_seed, indices, child):
    return np.array([np.random.default_rng(np.random.SeedSequence(master_seed, spawn_key=(int(i), child))).random()
                     for i in indices])


@settings(max_examples=60, deadline=None)
@given(master=st.one_of(st.integers(0, 2**32 - 1), st.integers(0, 2**64), st.integers(0, 2**200)),
       indices=st.lists(st.integers(0, 2**32 - 1), min_size=1, max_size=20),
       child=st.integers(0, 2**32 - 1))
@example(master=0, indices=[0, 1, 2**32 - 1], child=0)
@example(master=2**32, indices=[0], child=2)
def test_first_uniforms_are_numpys(master, indices, child):
    assert np.array_equal(first_uniforms(master, np.array(indices), child), _numpy(master, indices, child))


def test_a_campaigns_worth_of_draws_and_the_ranges_numpy_handles_itself():
    idx = np.arange(3000)
    assert np.array_equal(first_uniforms(20_261_215, idx, NOISE_CHILD), _numpy(20_261_215, idx, NOISE_CHILD))
    # Indices beyond one 32-bit word and negative seeds are passed to numpy (its words, its refusal).
    big = np.array([2**32, 2**40 + 3])
    assert np.array_equal(first_uniforms(5, big, 1), _numpy(5, big, 1))
    assert first_uniforms(5, np.array([], dtype=np.int64), 1).size == 0


def test_the_calibration_outcomes_are_the_draws_below_the_capability():
    u = _numpy(42, range(200), NOISE_CHILD)
    assert np.array_equal(bernoulli_outcomes(42, 200, 0.9), (u < 0.9).astype(np.int8))


def test_many_master_seeds_broadcast_against_many_indices():
    seeds, idx = np.array([0, 7, 2**32 - 1])[:, None], np.arange(5)[None, :]
    got = first_uniforms(seeds, idx, 2)
    assert got.shape == (3, 5)
    assert np.array_equal(got, np.stack([_numpy(int(m), range(5), 2) for m in seeds.ravel()]))
    # A seed array beyond one word goes to numpy's own objects, with the same result.
    wide = np.array([2**40])
    assert np.array_equal(first_uniforms(wide, np.arange(3), 1), _numpy(2**40, range(3), 1))
