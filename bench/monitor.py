"""Benchmark: the monitor's designed run lengths, measured (``clearance monitor``, issue 37).

1. The calibration domain: ``--streams`` independent field streams (outcome i of stream k is
   the calibration domain's draw for rollout i of a campaign with master seed k: Bernoulli(p)
   exactly) at the in-control capability p0 and at p0 − 0.03, each counted by the designed CUSUM
   until its alarm. The mean run length with its 95 % interval beside the exact value.
2. The lander: the shipped BC-EXPERT2-PPO-250k approved under ``paper``, then the same checkpoint
   run ``--lander-rollouts`` times under gustier conditions (``bench/gusty.toml``: ``stress``
   with wind 6–14 and turbulence 0.8–1.6), exported, and streamed into ``clearance monitor``:
   the episode of the alarm beside the designed delay and the exact delay at the measured rate.

    .venv/bin/python bench/monitor.py [--streams 2000] [--arl 1000] [--lander-rollouts 300]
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

from clearance.domains.calibration import NOISE_CHILD
from clearance.stats.monitoring import CusumDesign, design_cusum

CLEARANCE = str(Path(sys.executable).with_name("clearance"))
GUSTY = Path(__file__).with_name("gusty.toml")


def _run_length(job: tuple[CusumDesign, float, int]) -> int:
    design, p, seed = job
    state, n = 0, 0
    while True:
        u = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(n, NOISE_CHILD))).random()
        n += 1
        state = design.step(state, bool(u < p))
        if state >= design.threshold:
            return n


def measured(design: CusumDesign, p: float, streams: int, first_seed: int) -> dict[str, float]:
    with ProcessPoolExecutor() as pool:
        runs = np.array(list(pool.map(_run_length, [(design, p, first_seed + k) for k in range(streams)], chunksize=50)))
    mean, se = float(runs.mean()), float(runs.std(ddof=1) / np.sqrt(len(runs)))
    exact = design.average_run_length(p)
    return {"p": p, "streams": streams, "measured_mean": mean, "ci95": [mean - 1.96 * se, mean + 1.96 * se],
            "ci99": [mean - 2.576 * se, mean + 2.576 * se], "exact": exact, "z": (mean - exact) / se,
            "exact_in_ci": abs(mean - exact) <= 2.576 * se}


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([CLEARANCE, *args], capture_output=True, text=True)


def lander(design_args: list[str], rollouts: int) -> dict[str, object]:
    with tempfile.TemporaryDirectory() as d:
        approved, harsh, field = Path(d, "paper.db"), Path(d, "gusty.db"), Path(d, "gusty.jsonl")
        ok = _cli("validate", "--controller", "demo:bc-expert2-ppo-250k", "--conditions", "paper", "--ledger",
                  str(approved), "-q")
        if ok.returncode != 0:
            return {"error": f"the checkpoint was not approved under paper (exit {ok.returncode})"}
        _cli("validate", "--controller", "demo:bc-expert2-ppo-250k", "--conditions", str(GUSTY), "--fixed",
             "--max-rollouts", str(rollouts), "--min-rollouts", "1", "--allow-no-approval", "--ledger", str(harsh), "-q")
        _cli("ledger", str(harsh), "--export", str(field))
        safe = [json.loads(line)["safe"] for line in field.read_text().splitlines()]
        mon = _cli("monitor", str(approved), "--outcomes", str(field), "--json", *design_args)
        out = json.loads(mon.stdout)
    p_harsh = sum(safe) / len(safe)
    design = out["design"]
    d = CusumDesign(design["in_control"], design["degraded"], design["down"], design["up"], design["threshold"],
                    design["required_arl"])
    return {"gusty_rollouts": len(safe), "gusty_safe_rate": p_harsh, "exit": mon.returncode,
            "alarm_episode": (out["alarm"] or {}).get("episode"), "designed_delay": d.detection_delay,
            "delay_at_gusty_rate": d.average_run_length(min(max(p_harsh, 1e-6), 1 - 1e-6)),
            "arl_in_control": d.arl_in_control}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--streams", type=int, default=2000)
    ap.add_argument("--arl", type=float, default=1000.0)
    ap.add_argument("--p0", type=float, default=0.95)
    ap.add_argument("--lander-rollouts", type=int, default=300)
    ap.add_argument("--first-seed", type=int, default=1_000_000, help="stream k uses master seed first-seed + k")
    args = ap.parse_args()
    t0 = time.perf_counter()
    design = design_cusum(args.p0, round(args.p0 - 0.03, 12), args.arl)
    print(f"design: −{design.down} safe, +{design.up} unsafe, alarm ≥ {design.threshold}; exact ARL₀ "
          f"{design.arl_in_control:.1f} at p = {args.p0}, delay {design.detection_delay:.1f} at {args.p0 - 0.03:g}")
    rows = [measured(design, args.p0, args.streams, args.first_seed),
            measured(design, args.p0 - 0.03, args.streams, args.first_seed + args.streams)]
    for r in rows:
        print(f"  p = {r['p']:.2f}: {r['streams']} streams, mean run length {r['measured_mean']:.1f} "
              f"(95 % CI {r['ci95'][0]:.1f} … {r['ci95'][1]:.1f}; 99 % {r['ci99'][0]:.1f} … {r['ci99'][1]:.1f}), "
              f"exact {r['exact']:.1f}, z = {r['z']:+.2f}: {'inside' if r['exact_in_ci'] else 'OUTSIDE'} the 99 % CI")
    land = lander(["--arl", str(args.arl)], args.lander_rollouts) if args.lander_rollouts else {}
    if land:
        print(f"  lander: {land}")
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0 if all(r["exact_in_ci"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
