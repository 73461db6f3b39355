"""Benchmark: exact OC by dynamic programming vs a vectorized Monte Carlo.

Exact operating characteristics of the paper's rule with N_max = 1000 over 101 values
of p, against a Monte Carlo of 10,000 replications per p (the fastest form: threshold
lookups on cumulative sums, no per-path rule evaluation). Prints the median of several
timed repeats of each and their ratio, measured in one run.

    .venv/bin/python bench/oc.py [--repeats 5] [--replications 10000]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from clearance.stats import BayesianRule, monte_carlo_operating_characteristics, operating_characteristics
from clearance.stats.rule_base import _thresholds


def timed(fn, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--replications", type=int, default=10_000)
    ap.add_argument("--max-rollouts", type=int, default=1000)
    args = ap.parse_args()

    rule = BayesianRule(max_rollouts=args.max_rollouts)
    p = np.linspace(0.90, 1.0, 101)
    def dp_cold():
        _thresholds.cache_clear()  # include building the (n, S) decision lattice
        return operating_characteristics(rule, p)

    t_dp, oc = timed(dp_cold, args.repeats)
    t_mc, mc = timed(
        lambda: monte_carlo_operating_characteristics(rule, p, args.replications, np.random.default_rng(0)),
        max(1, args.repeats // 2),
    )
    err = float(np.max(np.abs(oc.approve - mc.approve)))
    print(f"rule: {rule!r}, {p.size} values of p")
    print(f"exact DP:          {t_dp:8.4f} s  (median of {args.repeats}, lattice build included)")
    print(f"Monte Carlo {args.replications}: {t_mc:8.4f} s  (median of {max(1, args.repeats // 2)})")
    print(f"ratio MC / DP:     {t_mc / t_dp:8.1f}x")
    print(f"max |P(approve) DP − MC| = {err:.4f}  (MC standard error ≤ {0.5 / np.sqrt(args.replications):.4f})")
    print(f"goal: DP ≤ 0.25 s and ≥ 50x faster than MC — {'met' if t_dp <= 0.25 and t_mc / t_dp >= 50 else 'NOT met'}")


if __name__ == "__main__":
    main()
