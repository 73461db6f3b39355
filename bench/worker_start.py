"""Benchmark: what a block of rollouts costs the local backend beyond its rollouts — fork the
workers, start them, hand out the indices, collect the rows, reap — on instant rollouts (the
calibration domain), with the BLAS pools scanned in the deciding process and handed to the
workers, a finished worker's exit looked for after 0.5 ms and backing off (as the backend does),
against each worker importing threadpoolctl and scanning its own pools, its exit looked for every
10 ms (as it did before).

    .venv/bin/python bench/worker_start.py [--blocks 40] [--rollouts 10] [--workers 1] [--torch]

``--torch`` imports torch in the deciding process first, as a campaign on an SB3 checkpoint or a
notebook does: a larger process forks more slowly.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import sys
import time
from unittest import mock

from clearance.domains import get_domain, load_conditions
from clearance.policies import load_controller
from clearance.rollout import LocalBackend, RolloutTask
from clearance.rollout import local as local_backend


def _block(backend: LocalBackend, task: RolloutTask, indices: list[int], before: bool) -> float:
    """One block's wall time; ``before``: as the backend was — threadpoolctl never imported in
    the deciding process (each worker imported it and scanned its pools itself) and a finished
    worker's exit looked for every 10 ms."""
    with contextlib.ExitStack() as stack:
        if before:
            stack.enter_context(mock.patch.object(local_backend, "EXIT_POLL", (0.01, 0.01)))
            stack.enter_context(mock.patch.object(local_backend, "thread_pools", lambda: None))
            stack.enter_context(mock.patch.dict(sys.modules))
            sys.modules.pop("threadpoolctl", None)
        t0 = time.perf_counter()
        got = list(backend.run(task, indices, lambda: False))
        elapsed = time.perf_counter() - t0
    if len(got) != len(indices):
        raise SystemExit(f"a block gave {len(got)} rows, expected {len(indices)}")
    return elapsed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=40)
    ap.add_argument("--rollouts", type=int, default=10)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--torch", action="store_true")
    args = ap.parse_args()
    if args.torch:
        import torch  # noqa: F401
    d = get_domain("calibration")
    task = RolloutTask(domain=d, controller=load_controller("candidate-1", d).controller,
                       conditions=load_conditions(d, "p0.99"), spec=d.default_spec(), master_seed=1)
    backend = LocalBackend(args.workers)
    times: dict[bool, list[float]] = {False: [], True: []}
    for b in range(3 + args.blocks):  # the two take turns block by block (the machine drifts); 3 to warm up
        for k, before in enumerate((False, True)):
            first = (2 * b + k) * args.rollouts
            elapsed = _block(backend, task, list(range(first, first + args.rollouts)), before)
            if b >= 3:
                times[before].append(elapsed)
    now, then = (statistics.median(times[k]) * 1e3 for k in (False, True))
    print(f"a block of {args.rollouts} instant rollouts on {args.workers} worker(s), median of {args.blocks}"
          f"{' (torch imported)' if args.torch else ''}:")
    print(f"  now (threadpoolctl's scan made before the fork, exit looked for from 0.5 ms): {now:6.1f} ms")
    print(f"  before (each worker importing threadpoolctl and scanning, exit every 10 ms):   {then:6.1f} ms  "
          f"(×{then / now:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
