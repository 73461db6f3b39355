"""Benchmark: how often a controller fit in simulation and unfit on the real system is approved,
with 0, 10 and 30 real trials (``validate --real-outcomes``, issue 37).

Repeated campaigns on the calibration domain: the simulated campaign is the paper's rule run
sequentially on Bernoulli(p_sim) outcomes (the calibration domain's own draws, seed k for
campaign k); the "real" system is the same domain at another capability p_real (a shifted
simulator), whose first r outcomes of campaign k (master seed 10⁷ + k) are the real trials.
For each (p_sim, p_real) and r, the fraction of campaigns whose decision on p_real is approve,
beside the simulated campaign's own approval (what a gate without real trials approves).

    .venv/bin/python bench/sim_to_real.py [--campaigns 2000] [--lander]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from clearance.domains.calibration import bernoulli_outcomes
from clearance.runs.real import real_verdict
from clearance.stats import BayesianRule
from clearance.stats.sequential import campaign_decision

REAL_TRIALS = (0, 10, 30)
CASES = ((0.99, 0.90, "fit in sim, unfit real"), (0.99, 0.99, "fit in sim, fit real"),
         (0.99, 0.95, "fit in sim, real at p0"))


def _campaign(job: tuple[float, float, int, tuple[float, float], int | None]) -> tuple[bool, list[bool]]:
    p_sim, p_real, k, prior, fixed = job
    rule = BayesianRule() if fixed is None else BayesianRule(max_rollouts=fixed)
    d = campaign_decision(rule, bernoulli_outcomes(k, rule.max_rollouts, p_sim), fixed=fixed is not None)
    real = bernoulli_outcomes(10_000_000 + k, max(REAL_TRIALS), p_real).astype(bool)
    approved = [real_verdict(d.successes, d.trials, rule, list(real[:r]), prior).decision == "approve"
                for r in REAL_TRIALS]
    return d.decision.value == "approve", approved


def table(campaigns: int, prior: tuple[float, float], fixed: int | None) -> list[dict[str, object]]:
    rows = []
    with ProcessPoolExecutor() as pool:
        for p_sim, p_real, label in CASES:
            got = list(pool.map(_campaign, [(p_sim, p_real, k, prior, fixed) for k in range(campaigns)], chunksize=50))
            sim_only = float(np.mean([g[0] for g in got]))
            with_real = {r: float(np.mean([g[1][i] for g in got])) for i, r in enumerate(REAL_TRIALS)}
            rows.append({"case": label, "p_sim": p_sim, "p_real": p_real, "campaigns": campaigns,
                         "sim_only_approves": sim_only, "real_rule_approves": with_real})
    return rows


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(Path(sys.executable).with_name("clearance")), *args], capture_output=True, text=True)


def lander() -> list[dict[str, object]]:
    """The shipped checkpoint validated under ``paper``; its "real" trials the same checkpoint under gustier
    conditions (``bench/gusty.toml``)."""
    out = []
    with tempfile.TemporaryDirectory() as d:
        harsh, field = Path(d, "gusty.db"), Path(d, "gusty.jsonl")
        _cli("validate", "--controller", "demo:bc-expert2-ppo-250k", "--conditions", str(Path(__file__).with_name("gusty.toml")), "--fixed",
             "--max-rollouts", "30", "--min-rollouts", "1", "--allow-no-approval", "--ledger", str(harsh), "-q",
             "--seed", "77")
        _cli("ledger", str(harsh), "--export", str(field))
        lines = field.read_text().splitlines()
        for r in (10, 30):
            part = Path(d, f"real{r}.jsonl")
            part.write_text("\n".join(lines[:r]) + "\n")
            got = _cli("validate", "--controller", "demo:bc-expert2-ppo-250k", "--conditions", "paper", "--json",
                       "--real-outcomes", str(part), "-q")
            v = json.loads(got.stdout)
            out.append({"real_trials": r, "real_failures": v["real"]["real_trials"] - v["real"]["real_successes"],
                        "sim": f"{v['decision']} (S = {v['successes']} of {v['trials']})",
                        "real_decision": v["real"]["decision"], "q_real": v["real"]["approval_probability"],
                        "exit": got.returncode})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", type=int, default=2000)
    ap.add_argument("--lander", action="store_true", help="also the lander example (paper → bench/gusty.toml)")
    ap.add_argument("--discount-prior", type=float, nargs=2, default=(1.0, 1.0), metavar=("C", "D"))
    ap.add_argument("--fixed", type=int, default=None, metavar="N",
                    help="simulated campaigns of N rollouts decided once (else the paper's sequential rule)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    print(f"discount prior Beta{tuple(args.discount_prior)}; simulated campaigns "
          f"{'sequential (the paper' + chr(39) + 's rule)' if args.fixed is None else f'fixed, N = {args.fixed}'}")
    for row in table(args.campaigns, tuple(args.discount_prior), args.fixed):
        real = "  ".join(f"{r} real: {v:.3f}" for r, v in row["real_rule_approves"].items())  # type: ignore[union-attr]
        print(f"{row['case']:<24} p_sim {row['p_sim']}, p_real {row['p_real']}: simulation alone approves "
              f"{row['sim_only_approves']:.3f};  {real}")
    if args.lander:
        for row in lander():
            print(f"  lander: {row}")
    print(f"({time.perf_counter() - t0:.0f} s, {args.campaigns} campaigns per case)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
