"""Benchmark: `clearance design`'s exact searches, and exact OC at N_max = 10⁴.

Runs the default design search (p0 0.95, α 0.05, p1 0.99, power 0.8, budget 1000) several
times and prints the median wall time, the number of candidate rules (every τ_A, τ_R,
N_min and N_max considered), the distinct lattices propagated and the rates; then the
exact OC of the paper's rule at N_max = 10⁴ over 21 values of p. Goals (issue 15):
search ≤ 10 s on 2 cores, OC at 10⁴ < 1 s.

Then the optimal boundary test (``--family optimal``) at several horizons and for the
high-reliability target (p0 0.99, p1 0.999), each the median of the repeats: E[N | p1],
E[N | p0], the randomized lower bound and the time. Goal (issue 26): ≤ 10 s for
N_max ≤ 1,000. Last, every family on the default requirements at N_max 171, the table the
README quotes.

    .venv/bin/python bench/design.py [--repeats 3] [--budget 1000] [--only optimal]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from clearance.stats import (
    BayesianRule,
    DesignRequirements,
    design_rule,
    fixed_n_test,
    operating_characteristics,
    optimal_test,
)
from clearance.stats.design import _design_rule, design_sprt
from clearance.stats.optimal import _optimal_test
from clearance.stats.rule_base import _thresholds

#: (label, requirements, horizon) of the optimal-test arms.
OPTIMAL_CASES = (
    ("default, N_max 171", dict(p0=0.95, alpha=0.05, p1=0.99, power=0.8), 171),
    ("default, N_max 500", dict(p0=0.95, alpha=0.05, p1=0.99, power=0.8), 500),
    ("default, N_max 1000", dict(p0=0.95, alpha=0.05, p1=0.99, power=0.8), 1000),
    ("p0 0.99, p1 0.999, N_max 1000", dict(p0=0.99, alpha=0.05, p1=0.999, power=0.8), 1000),
)


def optimal_arms(repeats: int) -> None:
    for label, req, horizon in OPTIMAL_CASES:
        times, d = [], None
        for _ in range(repeats):
            _optimal_test.cache_clear()
            t0 = time.perf_counter()
            d = optimal_test(max_rollouts=horizon, **req)
            times.append(time.perf_counter() - t0)
        t = statistics.median(times)
        print(f"optimal test, {label}: median {t:.2f} s over {repeats} runs; E[N | p1] {d.expected_rollouts_p1:.2f} "
              f"(lower bound {d.lower_bound:.2f}, {d.gap:.2%} above), E[N | p0] {d.expected_rollouts_p0:.2f}, "
              f"false approval {d.false_approval_rate:.4f}, power {d.power:.4f} — goal ≤ 10 s: "
              f"{'met' if t <= 10 else 'NOT met'}")


def families_table() -> None:
    """Every family at the default requirements, as the README's table: the Bayesian and SPRT
    searches over budget 1000 (the Bayesian one picks N_max 171), the optimal table on 171."""
    req = DesignRequirements()
    paper = BayesianRule()
    rows = []
    for label, rule in (("paper's rule (N 30–100)", paper), ("Bayesian-designed", design_rule(req).design.rule),
                        ("SPRT, Wald's bounds, truncation designed", design_sprt(req).rule)):
        oc = operating_characteristics(rule, [0.95, 0.99])
        rows.append((label, oc.approve[0], oc.approve[1], oc.expected_rollouts[0], oc.expected_rollouts[1],
                     rule.max_rollouts))
    fixed = fixed_n_test(0.95, 0.05, 0.99, 0.8)
    rows.append((f"fixed N, ≤ {fixed.max_failures} fail", fixed.false_approval_rate, fixed.power, fixed.rollouts,
                 fixed.rollouts, fixed.rollouts))
    best = optimal_test(max_rollouts=171)
    rows.append(("optimal boundary table", best.false_approval_rate, best.power, best.expected_rollouts_p0,
                 best.expected_rollouts_p1, best.rule.max_rollouts))
    p0_best = optimal_test(max_rollouts=171, minimize="p0")
    print("\n| rule | false approval | power | E[N | 0.95] | E[N | 0.99] | N_max |\n|---|---|---|---|---|---|")
    for label, far, pw, en0, en1, n in rows:
        print(f"| {label} | {far:.4f} | {pw:.4f} | {en0:.1f} | {en1:.1f} | {n} |")
    print(f"| limit: no test does better (randomized included) | ≤ 0.05 | ≥ 0.8 | {p0_best.lower_bound:.1f} | "
          f"{best.lower_bound:.1f} | 171 |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--budget", type=int, default=1000)
    ap.add_argument("--only", choices=["bayes", "optimal"], help="run one family's arms (and the table)")
    args = ap.parse_args()
    if args.only != "optimal":
        bayes_arms(args)
    if args.only != "bayes":
        optimal_arms(args.repeats)
        families_table()


def bayes_arms(args: argparse.Namespace) -> None:
    times, result = [], None
    for _ in range(args.repeats):
        _design_rule.cache_clear()  # design_rule keeps its answers per process; each repeat searches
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
