"""Benchmark: `clearance design`'s exact search, and exact OC at N_max = 10⁴.

Runs the default design search (p0 0.95, α 0.05, p1 0.99, power 0.8, budget 1000) several
times and prints the median wall time, the number of candidate rules (every τ_A, τ_R,
N_min and N_max considered), the distinct lattices propagated and the rates; then the
exact OC of the paper's rule at N_max = 10⁴ over 21 values of p. Goals (issue 15):
search ≤ 10 s on 2 cores, OC at 10⁴ < 1 s.

    .venv/bin/python bench/design.py [--repeats 3] [--budget 1000]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from clearance.stats import BayesianRule, DesignRequirements, design_rule, operating_characteristics
from clearance.stats.rules import _thresholds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--budget", type=int, default=1000)
    args = ap.parse_args()

    times, result = [], None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        result = design_rule(DesignRequirements(max_budget=args.budget))
        times.append(time.perf_counter() - t0)
    t = statistics.median(times)
    d = result.design
    print(f"design search, budget {args.budget}: median {t:.2f} s over {args.repeats} runs "
          f"({result.candidates:,} candidate rules, {result.lattices:,} distinct lattices propagated: "
          f"{result.candidates / t:,.0f} rules/s, {result.lattices / t:,.0f} lattice DPs/s)")
    print(f"  best: {d.rule!r}\n  false approval {d.false_approval_rate:.4f}, power {d.power:.4f}, "
          f"E[N | p0] {d.expected_rollouts_p0:.1f}, E[N | p1] {d.expected_rollouts_p1:.1f}")

    rule = BayesianRule(max_rollouts=10_000)
    p = np.linspace(0.90, 1.0, 21)
    oc_times = []
    for _ in range(args.repeats):
        _thresholds.cache_clear()
        t0 = time.perf_counter()
        operating_characteristics(rule, p)
        oc_times.append(time.perf_counter() - t0)
    print(f"exact OC, N_max = 10000, 21 p values (lattice build included): median {statistics.median(oc_times):.3f} s")


if __name__ == "__main__":
    main()
