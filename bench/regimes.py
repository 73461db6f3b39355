"""Benchmark and study: approval that holds in every regime, measured (issue 36, item 5).

Repeated campaigns on the calibration domain's draws: rollout i of campaign c draws its regime
from the condition child of the seed tree (``SeedSequence(c, spawn_key=(i, 0))``, by the regimes'
weights under G) and its outcome from the noise child (``(i, 2)``), safe iff u < p_regime — as a
campaign of the calibration domain with ``capability`` set per regime draws them. For each
scenario: how often the paper's rule (on the pooled outcomes) approves, with its exact OC at
the average capability beside it, and how often the regime rule (``stats/hierarchical.py``:
approve when P(p_k ≥ p0 for every k) ≥ τ_A) approves — rollouts drawn by G's weights, or
allocated to the regimes whose fitness is least settled (each regime's draws from its own
sub-distribution) — with the expected rollouts of each.

    .venv/bin/python bench/regimes.py [--campaigns 2000] [--other-campaigns 500] [--max-rollouts 500] [--look-every 10]
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from clearance._spawned import first_uniforms
from clearance.domains.calibration import NOISE_CHILD
from clearance.stats import BayesianRule, operating_characteristics
from clearance.stats.hierarchical import RegimeRule
from clearance.stats.regime_sequential import block_after
from clearance.stats.sequential import campaign_decision

CONDITION_CHILD = 0


@dataclass(frozen=True)
class Scenario:
    name: str
    capabilities: tuple[float, ...]
    weights: tuple[float, ...]

    @property
    def average(self) -> float:
        return float(np.dot(self.capabilities, self.weights))


SCENARIOS = (
    Scenario("one unfit regime (0.85, 20 % of G) among three at 0.99", (0.85, 0.99, 0.99, 0.99),
             (0.2, 0.8 / 3, 0.8 / 3, 0.8 / 3)),
    Scenario("fit in every regime (four at 0.99)", (0.99, 0.99, 0.99, 0.99), (0.25, 0.25, 0.25, 0.25)),
    Scenario("every regime at p0 (0.95)", (0.95, 0.95, 0.95, 0.95), (0.25, 0.25, 0.25, 0.25)),
)


def _u(c: int, big_n: int, child: int) -> np.ndarray:
    """The first uniform of child ``child`` of rollouts 0 … big_n − 1 of campaign c (the seed tree's)."""
    return first_uniforms(c, np.arange(big_n), child)


def _regimes_by_weight(sc: Scenario, c: int, big_n: int) -> np.ndarray:
    return np.searchsorted(np.cumsum(sc.weights), _u(c, big_n, CONDITION_CHILD) * sum(sc.weights), side="right")


def _pooled(job: tuple[Scenario, int, int]) -> tuple[str, int]:
    sc, c, big_n = job
    y = (_u(c, big_n, NOISE_CHILD) < np.asarray(sc.capabilities)[_regimes_by_weight(sc, c, big_n)]).astype(int).tolist()
    d = campaign_decision(BayesianRule(max_rollouts=big_n), y, fixed=False)
    return d.decision.value, d.trials


def _regime_campaign(job: tuple[Scenario, int, RegimeRule, bool]) -> tuple[str, int]:
    """One campaign of the regime rule, its rows drawn by G's weights or allocated block by block
    to the least settled regimes (the campaign engine's own policy, ``block_after``: regimes in
    turn until N_min, then each block to the regimes not yet settled fit, least fit first)."""
    sc, c, rule, allocate = job
    k = len(sc.capabilities)
    s, n = [0] * k, [0] * k
    regimes: list[int] = []
    outcomes: list[int] = []
    block: list[int] = []
    by_weight = _regimes_by_weight(sc, c, rule.max_rollouts).tolist()
    noise = _u(c, rule.max_rollouts, NOISE_CHILD).tolist()
    for i in range(rule.max_rollouts):
        if allocate and not block:
            block = block_after(rule, k, regimes, outcomes)
        regime = block.pop(0) if allocate else by_weight[i]
        safe = int(noise[i] < sc.capabilities[regime])
        regimes.append(regime)
        outcomes.append(safe)
        n[regime] += 1
        s[regime] += safe
        if rule.looks_at(i + 1):
            decision, post = rule.decide(s, n)
            if decision.value != "continue":
                return decision.value, i + 1
    return "continue", rule.max_rollouts


def _summary(results: list[tuple[str, int]]) -> dict[str, float]:
    return {"approve": float(np.mean([d == "approve" for d, _ in results])),
            "reject": float(np.mean([d == "reject" for d, _ in results])),
            "expected_rollouts": float(np.mean([t for _, t in results]))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaigns", type=int, default=2000, help="campaigns of the paper's rule and of the regime "
                                                                  "rule drawn by G, for the unfit scenario")
    ap.add_argument("--other-campaigns", type=int, default=500,
                    help="campaigns of every other cell (the regime rule costs ~25 ms a look)")
    ap.add_argument("--max-rollouts", type=int, default=500)
    ap.add_argument("--look-every", type=int, default=10)
    ap.add_argument("--only", type=int, nargs="*", default=None, help="scenario numbers to run (0, 1, 2)")
    ap.add_argument("--allocated-only", action="store_true",
                    help="only the regime rule with rows allocated to the least settled regimes")
    args = ap.parse_args()
    t0 = time.perf_counter()
    rule = RegimeRule(max_rollouts=args.max_rollouts, look_every=args.look_every)
    plain_rule = BayesianRule(max_rollouts=args.max_rollouts)
    print(f"paper's rule with N_max = {args.max_rollouts}; regime rule {rule.describe()}")
    with ProcessPoolExecutor() as pool:
        for number, sc in enumerate(SCENARIOS):
            if args.only is not None and number not in args.only:
                continue
            many = range(args.campaigns if number == 0 else args.other_campaigns)
            few = range(args.other_campaigns)
            exact = operating_characteristics(plain_rule, [sc.average])
            print(f"{sc.name} (G average {sc.average:.3f}):")
            if not args.allocated_only:
                plain = _summary(list(pool.map(_pooled, [(sc, c, args.max_rollouts) for c in many], chunksize=20)))
                by_g = _summary(list(pool.map(_regime_campaign, [(sc, c, rule, False) for c in many], chunksize=10)))
                print(f"  paper's rule, pooled ({len(many)}):        approves {plain['approve']:.3f} (exact "
                      f"{exact.approve[0]:.3f}), E[N] {plain['expected_rollouts']:.1f} (exact "
                      f"{exact.expected_rollouts[0]:.1f})")
                print(f"  regime rule, drawn by G ({len(many)}):     approves {by_g['approve']:.3f}, rejects "
                      f"{by_g['reject']:.3f}, E[N] {by_g['expected_rollouts']:.1f}")
            alloc = _summary(list(pool.map(_regime_campaign, [(sc, c, rule, True) for c in few], chunksize=10)))
            print(f"  regime rule, least settled ({len(few)}): approves {alloc['approve']:.3f}, rejects "
                  f"{alloc['reject']:.3f}, E[N] {alloc['expected_rollouts']:.1f}", flush=True)
    print(f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
