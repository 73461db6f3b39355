import dataclasses
import os
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clearance.domains import load_conditions
from clearance.errors import InvalidInputError, RuntimeFailure
from clearance.rollout import LocalBackend, RolloutTask, rollout_seeds, run_inline
from clearance.rollout.local import EXIT_GRACE
from clearance.rollout.seeds import tree_env_seed
from tests.fakes import CenteringController, FakeDomain, FaultPlan, FaultyController, env_seed_of


def make_task(plan=None, controller=None, seed=11, batch=4):
    d = FakeDomain(plan)
    return RolloutTask(d, controller or CenteringController(), load_conditions(d, "default"), d.default_spec(),
                       master_seed=seed, batch_size=batch)


def outcomes(results):
    return [(r.index, r.seed, r.safe, round(r.reward, 9), r.length, r.end_reason) for r in results]


def test_seeds_are_pure_functions_of_master_and_index():
    a, b = rollout_seeds(5, 17), rollout_seeds(5, 17)
    assert a.env_seed == b.env_seed
    assert a.condition_rng.random() == b.condition_rng.random()
    # The same as SeedSequence(master).spawn(n)[i] (DESIGN: seeds from spawn).
    child = np.random.SeedSequence(5).spawn(18)[17]
    assert int(child.spawn(4)[1].generate_state(1, np.uint32)[0]) == a.env_seed
    assert rollout_seeds(5, 18).env_seed != a.env_seed


def test_same_seed_same_outcomes_any_batch_size():
    r1 = run_inline(make_task(batch=1), range(40))
    r2 = run_inline(make_task(batch=7), range(40))
    assert outcomes(r1) == outcomes(r2)
    assert run_inline(make_task(seed=12), range(40)) != r1


def test_one_vs_two_workers_identical():
    task = make_task()
    one = sorted(LocalBackend(1).run(task, list(range(60)), lambda: False), key=lambda r: r.index)
    two = sorted(LocalBackend(2, chunk_size=3).run(task, list(range(60)), lambda: False), key=lambda r: r.index)
    assert outcomes(one) == outcomes(two)
    assert [r.conditions for r in one] == [r.conditions for r in two]


def test_forced_crash_nan_and_exception_are_recorded_not_dropped():
    plan = FaultPlan(crash_at={env_seed_of(11, 3): 2}, nan_obs_at={env_seed_of(11, 5): 1},
                     raise_at={env_seed_of(11, 7): 2}, raise_on_start={env_seed_of(11, 9)})
    results = run_inline(make_task(plan), range(12))
    assert [r.index for r in results] == list(range(12))
    by = {r.index: r for r in results}
    assert by[3].end_reason == "crash" and not by[3].safe and by[3].length == 2
    assert by[5].end_reason == "error" and "NaN" in by[5].error
    assert by[7].end_reason == "error" and "forced failure in step" in by[7].error
    assert by[9].end_reason == "error" and "forced failure on start" in by[9].error
    assert all(not by[i].safe for i in (3, 5, 7, 9))
    # The others are unaffected by their batch-mates' faults.
    clean = {r.index: r for r in run_inline(make_task(), range(12))}
    for i in (0, 1, 2, 4, 6, 8, 10, 11):
        assert outcomes([by[i]]) == outcomes([clean[i]])


@pytest.mark.parametrize("mode", ["raise", "nan", "shape"])
def test_faulty_controller_errors_only_its_rollouts(mode):
    # Fails whenever it sees x > 0.05: those rollouts end with "error", the rest finish.
    ctrl = FaultyController(mode, lambda o: o[0] > 0.05)
    results = run_inline(make_task(controller=ctrl), range(30))
    assert len(results) == 30
    errored = [r for r in results if r.end_reason == "error"]
    assert errored, "the fault should have been triggered"
    assert all(r.error and not r.safe for r in errored)
    assert any(r.end_reason != "error" for r in results)


def test_stop_request_ends_early():
    task = make_task()
    seen = []
    for r in LocalBackend(2, chunk_size=2).run(task, list(range(2000)), lambda: len(seen) >= 20):
        seen.append(r)
    assert 20 <= len(seen) < 2000



class _HangsInWorker(CenteringController):
    """Never returns from its first call in a worker (a hung controller)."""

    def __init__(self, parent: int) -> None:
        self.parent = parent

    def act(self, observations, generators=None):
        if os.getpid() != self.parent:
            time.sleep(3600)
        return super().act(observations, generators)


def test_a_stuck_worker_is_ended_as_soon_as_the_stall_timeout_says_so():
    # Silent past the stall timeout, a worker will not exit of its own accord: it is terminated at
    # once, not after the 5 s that stopped workers get to finish a rollout (EXIT_GRACE).
    task = make_task(controller=_HangsInWorker(os.getpid()))
    t0 = time.monotonic()
    with pytest.raises(RuntimeFailure, match="no rollout finished"):
        list(LocalBackend(1, stall_timeout=0.5).run(task, list(range(4)), lambda: False))
    assert time.monotonic() - t0 < 0.5 + EXIT_GRACE - 1.0

class _BlasThreads:
    """Acts 0 and writes, from the worker it runs in, how many threads its BLAS pools use."""

    def __init__(self, path):
        self.path = path

    def act(self, obs, gens=None):
        from threadpoolctl import threadpool_info

        self.path.write_text(repr(sorted({p["num_threads"] for p in threadpool_info()})))
        return np.zeros((len(obs), 1))


def test_each_worker_runs_its_blas_pools_on_one_thread(tmp_path):
    """The deciding process scans the pools before the fork (``thread_pools``); each worker limits
    what it holds to one thread, and the deciding process keeps its own."""
    from threadpoolctl import threadpool_info

    before = [p["num_threads"] for p in threadpool_info()]
    if max(before, default=1) <= 1:
        pytest.skip("this process's BLAS runs on one thread already: nothing to tell apart")
    seen = tmp_path / "threads"
    list(LocalBackend(2).run(make_task(controller=_BlasThreads(seen)), list(range(8)), lambda: False))
    assert seen.read_text() == "[1]"
    assert [p["num_threads"] for p in threadpool_info()] == before


@settings(max_examples=200, deadline=None)
@given(master=st.integers(0, 2**63 - 1), index=st.integers(0, 2**31 - 1))
def test_the_reset_seed_alone_is_the_one_of_the_four_streams(master, index):
    """``tree_env_seed`` reads the node ``rollout_seeds`` spawns as its second child directly."""
    assert tree_env_seed(master, index) == rollout_seeds(master, index).env_seed


def test_a_tasks_reset_seed_is_its_streams_one_in_a_design_too():
    task = make_task(seed=7)
    assert [task.env_seed_of(i) for i in range(20)] == [task.seeds_of(i).env_seed for i in range(20)]
    design = dataclasses.replace(task, nuisance={3: 11, 4: 11})
    assert design.env_seed_of(3) == design.seeds_of(3).env_seed == rollout_seeds(7, 11).env_seed
    with pytest.raises(InvalidInputError, match="rollout index"):
        tree_env_seed(7, 2**31)
