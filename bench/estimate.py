"""Benchmark: ``clearance estimate`` against a large plain Monte Carlo reference (issue 23).

BC-EXPERT2-PPO-250k (the demo checkpoint) under ``paper``, in one run:

1. the reference: a plain campaign of ``--reference`` rollouts (default 20,000) on master seed
   424242, which no estimate below uses (``--reference-ledger`` reuses one already run);
2. ``estimate --method is-ce``, ``sis-ce`` and ``mc`` to ``--target-rse`` (default 0.2) on each of
   ``--seeds`` (default 1);
3. for each: whether its interval covers the reference, the rollouts it spent, and the
   plain-sampling rollouts its standard error is worth (the gain);
4. what any proposal over ζ could gain, measured by each estimate itself (``--rerun-failures``:
   each failure it used re-run K times at its ζ with fresh nuisance): Hölder's bound from the
   re-fail rate and the maximum-likelihood value (``stats/proposal_gain.py``). (An in-sample
   logistic fit of p(ζ) to the reference, which this bench printed before, is neither a bound
   nor an estimate: flexible fits give anything up to ×434 in sample.)

Goal (issue 23): the IS interval covers the reference; ≥ 10× fewer rollouts than plain MC for
the same relative standard error — or, where failures are spread over ζ, the tool says so.

    .venv/bin/python bench/estimate.py [--reference 20000] [--reference-ledger PATH] [--target-rse 0.2] [--rerun-failures 10]
        [--methods is-ce,sis-ce,mc] [--seeds 1,2,3]

Goal (issue 35): ``sis-ce`` covers the reference on each of 3 seeds with a median of rollouts spent
(adaptation included) ≤ 1/5 of what plain sampling needs for the same relative standard error.
"""

from __future__ import annotations

import argparse
import json
import math
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from clearance.domains import get_domain, load_conditions
from clearance.policies import load_controller
from clearance.search.estimate import estimate
from clearance.search.runner import SearchSettings

CONTROLLER = Path(__file__).resolve().parents[1] / "src" / "clearance" / "demo" / "bc-expert2-ppo-250k"
REFERENCE_SEED = 424242


def reference_rows(args: argparse.Namespace) -> tuple[list[dict], np.ndarray, float]:
    path = args.reference_ledger
    t0 = time.perf_counter()
    if path is None or not Path(path).exists():
        path = path or str(Path(tempfile.mkdtemp(prefix="clearance-bench-")) / "reference.db")
        clearance = str(Path(sys.executable).with_name("clearance"))
        subprocess.run([clearance, "validate", "--controller", str(CONTROLLER), "--conditions", "paper", "--fixed",
                        "--max-rollouts", str(args.reference), "--seed", str(REFERENCE_SEED), "--ledger", path, "-q",
                        "--workers", str(args.workers)], check=False, capture_output=True)
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    rows = con.execute("SELECT conditions_json, safe FROM rollouts ORDER BY idx").fetchall()
    return [json.loads(c) for c, _ in rows], np.array([1 - s for _, s in rows], dtype=float), time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reference", type=int, default=20000)
    ap.add_argument("--reference-ledger")
    ap.add_argument("--target-rse", type=float, default=0.2)
    ap.add_argument("--budget", type=int, default=20000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rerun-failures", type=int, default=10)
    ap.add_argument("--methods", default="is-ce,sis-ce,mc", help="comma-separated estimate methods")
    ap.add_argument("--seeds", default="1", help="comma-separated master seeds, one estimate of each method per seed")
    args = ap.parse_args()
    domain = get_domain("lunar-lander")
    g = load_conditions(domain, "paper")
    controller = load_controller(str(CONTROLLER), domain)
    conditions, failed, wall = reference_rows(args)
    n, f = len(failed), int(failed.sum())
    p_ref = f / n
    half = 1.96 * math.sqrt(p_ref * (1 - p_ref) / n)
    print(f"reference: {f} failures in {n} plain rollouts (seed {REFERENCE_SEED}): p = {p_ref:.5f} "
          f"± {half:.5f} (95 %), {wall:.0f} s")
    print(f"plain rollouts for a relative standard error of {args.target_rse:g} at this p: "
          f"{(1 - p_ref) / (p_ref * args.target_rse**2):.0f}")
    plain_needed = (1 - p_ref) / (p_ref * args.target_rse**2)
    spent: dict[str, list[int]] = {}
    for method, seed in ((m, int(k)) for m in args.methods.split(",") for k in args.seeds.split(",")):
        s = SearchSettings(domain=domain, controller=controller, conditions=g, spec=domain.default_spec(),
                           master_seed=seed, workers=args.workers)
        t0 = time.perf_counter()
        r = estimate(s, method=method, target_rse=args.target_rse, budget=args.budget,
                     rerun_failures=args.rerun_failures)
        e = r.estimate
        covers = e.confidence_interval is not None and e.confidence_interval[0] <= p_ref <= e.confidence_interval[1]
        interval = "—" if e.confidence_interval is None else f"[{e.confidence_interval[0]:.5f}, {e.confidence_interval[1]:.5f}]"
        spent.setdefault(method, []).append(e.spent)
        print(f"{method:6s} seed {seed}  p̂ = {e.estimate if e.estimate is not None else '—'}  {interval}  covers the reference: "
              f"{covers}  rse {e.relative_standard_error}  spent {e.spent}  gain ×{r.gain if r.gain is None else round(r.gain, 2)}"
              f"  {time.perf_counter() - t0:.0f} s")
        if r.proposal_gain is not None:
            pg = r.proposal_gain
            print(f"       a proposal over ζ could gain: {pg.failures} failures × {pg.reruns_each} re-runs fail again in "
                  f"{pg.refail_rate:.1%}: at most ×{pg.upper_bound:.2f} (×{pg.upper_bound_high:.2f} at the upper end of "
                  f"that rate's 95 % interval), ×{pg.ml_gain if pg.ml_gain is None else round(pg.ml_gain, 2)} at "
                  f"maximum likelihood; {r.reruns} re-run rollouts")
        if r.note():
            print(f"       note: {r.note()}")
    for method, n in spent.items():
        median = float(np.median(n))
        print(f"{method:6s} median rollouts spent {median:.0f} over seeds {args.seeds}: {median / plain_needed:.2f} of "
              f"the {plain_needed:.0f} plain sampling needs for that error at the reference's p")


if __name__ == "__main__":
    main()
