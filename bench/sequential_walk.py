"""Benchmark: the sequential sampler where the per-step draws decide (issue 35).

The test suite's random walk (``tests/search/walk_domain.py``: 20 steps of U(−1, 1) drawn from the
environment's own generator, failure when the sum exceeds 8, ζ irrelevant): P(fail) = 8.03·10⁻⁴
exactly (the Irwin–Hall tail). ``estimate --method sis-ce`` on ``--seeds`` master seeds to
``--target-rse``: its estimates against the exact value, the rollouts each spent (adaptation
included) and the gain over the plain sampling that the same relative error needs.

    PYTHONPATH=. .venv/bin/python bench/sequential_walk.py [--seeds 8] [--target-rse 0.2]
"""

from __future__ import annotations

import argparse
import statistics

from clearance.search.estimate import estimate
from tests.search.threshold_domain import settings
from tests.search.walk_domain import WalkDomain, failure_probability


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--target-rse", type=float, default=0.2)
    args = ap.parse_args()
    p = failure_probability()
    plain = (1 - p) / (p * args.target_rse**2)
    print(f"exact P(fail) = {p:.6g}; plain sampling needs {plain:,.0f} rollouts for a relative error of {args.target_rse:g}")
    spent, covered = [], 0
    for seed in range(args.seeds):
        r = estimate(settings(WalkDomain(), seed=seed), method="sis-ce", target_rse=args.target_rse, budget=20000)
        e = r.estimate
        lo, hi = e.confidence_interval or (float("nan"), float("nan"))
        covered += lo <= p <= hi
        spent.append(r.spent)
        print(f"seed {seed}: {e.estimate:.6g} [{lo:.6g}, {hi:.6g}]  rse {e.relative_standard_error:.3f}  spent {r.spent}  "
              f"gain ×{r.gain:.1f}")
    median = statistics.median(spent)
    print(f"intervals covering the exact value: {covered}/{args.seeds}; median spent {median:.0f} = 1/{plain / median:.0f} "
          "of plain sampling's")


if __name__ == "__main__":
    main()
