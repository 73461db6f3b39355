"""Benchmark: the cost of running a controller in its own process (issue 25).

One worker-side handle (``ControllerProcess``) and its child, as a campaign's worker uses
them: the median time of one batched call, for a controller that costs nothing
(``tests.policies.user_controllers:steady``) and for the PPO of ``bench/throughput.py`` as
user code, beside the same PPO called in this process. The difference is the exchange:
two messages on a socket pair and the shared-memory buffers.

    .venv/bin/python bench/controller_process.py [--model models/ppo-1M.zip] [--calls 3000]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.policies.user_controllers


def _median_call(fn, calls: int) -> float:
    for _ in range(100):
        fn()
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="models/ppo-1M.zip")
    ap.add_argument("--calls", type=int, default=3000)
    args = ap.parse_args()
    os.environ["CLEARANCE_BENCH_MODEL"] = args.model
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # throughput_controllers
    from clearance.domains import get_domain
    from clearance.policies.isolation import ControllerRef
    from clearance.policies.isolation.process import ControllerProcess
    from clearance.policies.loader import load_controller_here
    from clearance.rollout.seeds import rollout_seeds

    d = get_domain()
    if hasattr(os, "sched_setaffinity"):  # as a local worker runs: one core for it and its child
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(f"{os.cpu_count()} CPUs, Python {sys.version.split()[0]}, median of 5 × {args.calls} calls")
    for rows in (16, 32):
        obs = np.random.default_rng(0).normal(size=(rows, d.observation_dim)).astype(np.float32)
        here = load_controller_here("throughput_controllers:ppo", d).controller
        t_here = _median_call(lambda: here.act(obs), args.calls)
        for source in ("tests.policies.user_controllers:steady", "throughput_controllers:ppo"):
            process = ControllerProcess(ControllerRef(source), d, rows)
            for slot in range(rows):
                process.begin(slot, rollout_seeds(0, slot).controller_rng)
            t = _median_call(lambda: process.act(obs, list(range(rows))), args.calls)
            process.close()
            print(f"{rows} rows, {source:40s} in its process: {t:7.1f} µs a call")
        print(f"{rows} rows, {'the same PPO in this process':40s}               {t_here:7.1f} µs a call")


if __name__ == "__main__":
    main()
