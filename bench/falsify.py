"""Benchmark: ``clearance falsify`` against plain sampling from G (issue 23).

BC-EXPERT2-PPO-250k (the demo checkpoint) under ``paper``, the same budget for every arm in
one run: each search method (thompson — the default —, cma, cem), a scrambled Sobol' sequence
through G's quantiles, and plain sampling from G (``random``). Each arm on several master
seeds; per arm the median failures per 1,000 rollouts, the ratio to plain sampling in the
same run, and the failure modes found (by the mode rule of ``clearance.search.modes``).
Plain sampling at 1,000 rollouts sees ~6 failures, so its rate is noisy: the ratio is also
given against ``--reference-rate`` (the rate of a large plain campaign, e.g. bench/estimate.py's
20,000-rollout reference; default 6.3 per 1,000, measured so).

Goal: the default search ≥ 20× plain sampling's failures per rollout, and ≥ 2 distinct modes.

    .venv/bin/python bench/falsify.py [--budget 1000] [--seeds 3] [--workers 2]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from clearance.domains import get_domain, load_conditions
from clearance.policies import load_controller
from clearance.search import FALSIFY_METHODS
from clearance.search.falsify import falsify
from clearance.search.runner import SearchSettings

CONTROLLER = Path(__file__).resolve().parents[1] / "src" / "clearance" / "demo" / "bc-expert2-ppo-250k"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=1000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--methods", default=",".join(FALSIFY_METHODS))
    ap.add_argument("--reference-rate", type=float, default=6.3, help="plain failures per 1,000 of a large run")
    args = ap.parse_args()
    domain = get_domain("lunar-lander")
    conditions = load_conditions(domain, "paper")
    controller = load_controller(str(CONTROLLER), domain)
    rows: dict[str, list[tuple[float, int, float]]] = {}
    for method in args.methods.split(","):
        for seed in range(1, args.seeds + 1):
            s = SearchSettings(domain=domain, controller=controller, conditions=conditions,
                               spec=domain.default_spec(), master_seed=seed, workers=args.workers)
            t0 = time.perf_counter()
            r = falsify(s, method=method, budget=args.budget)
            wall = time.perf_counter() - t0
            modes = sum(len(m.members) >= 2 for m in r.modes)
            rows.setdefault(method, []).append((1000 * r.failures / args.budget, modes, wall))
            print(f"{method:8s} seed {seed}: {r.failures:4d} failures ({1000 * r.failures / args.budget:6.1f} per "
                  f"1,000), {len(r.modes)} modes ({modes} with ≥ 2 members), {wall:5.1f} s", flush=True)
    plain = statistics.median(v[0] for v in rows.get("random", [(args.reference_rate, 0, 0.0)]))
    print(f"\nmedians over {args.seeds} seeds, budget {args.budget} (plain sampling in this run: {plain:.1f} per 1,000)")
    for method, v in rows.items():
        rate = statistics.median(x[0] for x in v)
        ratio = rate / plain if plain else float("inf")
        print(f"{method:8s} {rate:6.1f} per 1,000   ×{ratio:6.1f} plain (this run)   ×{rate / args.reference_rate:6.1f} "
              f"the reference rate   modes with ≥ 2 members {statistics.median(x[1] for x in v):.0f}   "
              f"{statistics.median(x[2] for x in v):.1f} s")


if __name__ == "__main__":
    main()
