"""Benchmark: the seed tree's first uniforms on arrays (``clearance._spawned``) against numpy's own
objects, one SeedSequence and one Generator per rollout — the same bits, checked here too.

    .venv/bin/python bench/spawned.py [--campaigns 300] [--horizon 171] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from clearance._spawned import first_uniforms
from clearance.domains.calibration import NOISE_CHILD


def _numpy(seeds: np.ndarray, horizon: int) -> np.ndarray:
    return np.array([[np.random.default_rng(np.random.SeedSequence(int(m), spawn_key=(i, NOISE_CHILD))).random()
                      for i in range(horizon)] for m in seeds])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", type=int, default=300)
    ap.add_argument("--horizon", type=int, default=171)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    seeds = 20_261_215 + np.arange(args.campaigns)
    slow, fast = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        expected = _numpy(seeds, args.horizon)
        t1 = time.perf_counter()
        got = first_uniforms(seeds[:, None], np.arange(args.horizon)[None, :], NOISE_CHILD)
        t2 = time.perf_counter()
        if not np.array_equal(expected, got):
            raise SystemExit("the arrays differ from numpy's own draws")
        slow.append(t1 - t0)
        fast.append(t2 - t1)
    n = args.campaigns * args.horizon
    a, b = statistics.median(slow), statistics.median(fast)
    print(f"{n:,} draws, medians of {args.repeats}: numpy objects {a:.3f} s, arrays {b:.4f} s (×{a / b:.0f}), "
          "bit for bit the same")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
