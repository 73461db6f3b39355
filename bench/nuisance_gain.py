"""Benchmark: what a tilt of the lander's per-step dispersion could gain, measured from plain rollouts (issue 35).

``estimate --method sis-ce`` tilts the engine dispersion per bin of the state. Whether any such
proposal can beat plain sampling is measurable without running it: ``--rollouts`` plain rollouts of
BC-EXPERT2-PPO-250k under ``paper`` (default 3,000), each steered by the untilted proposal with its
draws unmoved — bit for bit the plain rows — so every row records its per-bin draw counts and sums.
For any proposal Q over the bins, the defensive-mixture estimator's second moment is
E_Q̃[(1{fail}·w)²] = E_P[1{fail}·w], w = 1/(λ + (1 − λ)·Q/P(path)) (Q̃ = λP + (1 − λ)Q), so its
gain over plain sampling, p(1 − p) / (E_P[1{fail}·w] − p²), is estimated from the plain rows:

- the cross-entropy tilts ``sis-ce`` fits (its update, ``stats.tilted_uniform.cross_entropy_tilts``),
  fitted to the failures of one half of the rows and evaluated on the other half (cross-fitted:
  in-sample, a fit of 96 tilts to 20 failures is optimistic by construction), and in-sample beside it;
- physically motivated fixed tilts: less main-engine thrust near the ground (a harder landing),
  more of it, a sideways push.

    .venv/bin/python bench/nuisance_gain.py [--rollouts 3000] [--workers 2] [--seed 7]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from clearance.domains import get_domain
from clearance.domains.lunar_lander.nuisance import ALTITUDE_BANDS, BINS, PHASES
from clearance.domains.nuisance import NUISANCE_KEY, Steering, TiltProposal, bin_statistics, steered_log_weight
from clearance.policies import load_controller
from clearance.rollout.engine import RolloutTask
from clearance.rollout.local import LocalBackend
from clearance.stats.tilted_uniform import cross_entropy_tilts

CONTROLLER = Path(__file__).resolve().parents[1] / "src" / "clearance" / "demo" / "bc-expert2-ppo-250k"
SHARE = 0.2


def plain_rows(n: int, workers: int, seed: int) -> list:
    domain = get_domain("lunar-lander")
    conditions = domain.resolve_conditions(domain.presets()["paper"])
    task = RolloutTask(domain, load_controller(str(CONTROLLER), domain).controller, conditions,
                       domain.default_spec(), master_seed=seed, batch_size=16)
    task.steering = {i: Steering(TiltProposal.untilted(BINS), moved=False) for i in range(n)}
    return sorted(LocalBackend(workers).run(task, list(range(n)), lambda: False), key=lambda r: r.index)


def gain(rows: list, proposal: TiltProposal, p: float) -> str:
    """p(1 − p) / (E_P[1{fail}·w] − p²) over ``rows`` (plain draws), w the defensive-mixture weight;
    where the variance estimate is not positive (few failures), the bound p(1 − p) / E_P[1{fail}·w]."""
    second = sum(math.exp(steered_log_weight(r.extra[NUISANCE_KEY], proposal, SHARE)) for r in rows if not r.safe) \
        / len(rows)
    if second == 0:
        return "— (no failure among these rows)"
    if second <= p * p:
        return f"≥ ×{p * (1 - p) / second:.2f} (variance estimate not positive: too few failures to say more)"
    return f"×{p * (1 - p) / (second - p * p):.2f}"


def as_proposal(tilts: np.ndarray) -> TiltProposal:
    return TiltProposal(BINS.component, BINS.name, tuple(tuple(float(v) for v in row) for row in tilts))


def fixed(dim: int, theta: float, below: float, engines: str) -> TiltProposal:
    """θ on draw ``dim`` in every descent bin below altitude ``below`` where ``engines`` fire."""
    tilts = np.zeros((BINS.dims, BINS.count))
    bands = len(ALTITUDE_BANDS) + 1
    for b in range(BINS.count):
        phase, band, engine = b // (bands * 4), (b // 4) % bands, b % 4
        fires = {"any": True, "main": engine in (1, 3), "side": engine in (2, 3)}[engines]
        if PHASES[phase] == "descent" and band < len(ALTITUDE_BANDS) and ALTITUDE_BANDS[band] <= below and fires:
            tilts[dim, b] = theta
    return as_proposal(tilts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rollouts", type=int, default=3000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    t0 = time.perf_counter()
    rows = plain_rows(args.rollouts, args.workers, args.seed)
    failed = np.array([not r.safe for r in rows])
    p = failed.mean()
    print(f"{args.rollouts} plain rollouts (seed {args.seed}), {failed.sum()} failures: p = {p:.5f} "
          f"({time.perf_counter() - t0:.0f} s)")
    counts, sums = bin_statistics([r.extra[NUISANCE_KEY] for r in rows], BINS)
    half = np.arange(len(rows)) % 2 == 0
    for name, limit in (("cross-entropy tilts (|θ| ≤ 1, as sis-ce fits them)", 1.0), ("cross-entropy tilts, |θ| ≤ 3", 3.0)):
        fits = {side: as_proposal(cross_entropy_tilts(counts, sums, (failed & (half == side)).astype(float),
                                                      prior=20.0, limit=limit)) for side in (True, False)}
        held_out = [gain([r for r, h in zip(rows, half) if h != side], fits[side], p) for side in (True, False)]
        whole = as_proposal(cross_entropy_tilts(counts, sums, failed.astype(float), prior=20.0, limit=limit))
        print(f"{name}: cross-fitted {held_out[0]} and {held_out[1]}; in sample {gain(rows, whole, p)}")
    for dim, theta, below, engines, what in ((0, -1.0, 0.1, "main", "less thrust below y = 0.1"),
                                             (0, -2.0, 0.05, "main", "much less thrust below y = 0.05"),
                                             (0, -0.5, 0.4, "main", "a little less thrust below y = 0.4"),
                                             (0, 1.0, 0.1, "main", "more thrust below y = 0.1"),
                                             (1, 1.0, 0.1, "any", "a sideways push below y = 0.1")):
        print(f"fixed: {what} (θ = {theta:g} on draw {dim}): {gain(rows, fixed(dim, theta, below, engines), p)}")


if __name__ == "__main__":
    main()
