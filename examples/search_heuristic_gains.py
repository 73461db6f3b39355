"""How ``expert-heuristic``'s gains were found: a random local search over the heuristic's law.

    .venv/bin/python examples/search_heuristic_gains.py                      # round 1 → expert-heuristic
    .venv/bin/python examples/search_heuristic_gains.py --round 2            # round 2 → expert-heuristic-2

Each proposal perturbs 3 of the 11 gains of the best law so far (log-normal, σ 0.25; the
``sink`` offset additively, σ 0.03) and scores it on 200 rollouts under ``paper`` on master
seed 4242; the best is then checked on 1000 rollouts of another seed (77). Both seeds are
disjoint from the study's (0 and 0 + 1000003), so the study's numbers are not selected on.
Recorded run: best 200/200 at proposal 26; 994/1000 on seed 77 (tuned-heuristic: 953).

Round 2 starts from round 1's gains: 45 proposals of 2 gains (σ 0.15, sink σ 0.02), 300
rollouts on master seed 4243, generator seed 1; best 299/300 at proposal 12; checked on
1000 rollouts of seed 78: 997 (round 1's gains: 990).
"""

from __future__ import annotations

import json
import sys
from collections import Counter

import numpy as np

import clearance
from clearance.domains.lunar_lander import ExpertHeuristicController, HeuristicController, TunedHeuristicController

#: The tuned heuristic's gains: where the search starts.
START = dict(TunedHeuristicController.GAINS)


class Law(HeuristicController):
    def __init__(self, gains: dict[str, float]) -> None:
        self.GAINS = gains


def score(gains: dict[str, float], n: int, seed: int) -> tuple[float, Counter]:
    # A fixed-N campaign of n rollouts on master seed ``seed``: rollout i is the same whichever
    # process computes it, so the score is the law's on those n seeds.
    verdict = clearance.validate(Law(gains), conditions="paper", seed=seed, fixed=True, min_rollouts=n,
                                 max_rollouts=n, progress=False, allow_no_approval=True)
    results = verdict.rollouts[:n]
    return sum(r.safe for r in results) / n, Counter(r.end_reason for r in results)


#: (start, proposals, gains per proposal, σ, sink σ, rollouts, search seed, generator seed, check seed)
ROUNDS = {1: (START, 60, 3, 0.25, 0.03, 200, 4242, 0, 77),
          2: (ExpertHeuristicController.GAINS, 45, 2, 0.15, 0.02, 300, 4243, 1, 78)}


def main(round_: int) -> None:
    start, proposals, k_gains, sigma, sink_sigma, n, seed, gen_seed, check_seed = ROUNDS[round_]
    rng = np.random.default_rng(gen_seed)
    best = (score(start, n, seed)[0], dict(start))
    print("start", best[0], flush=True)
    for it in range(proposals):
        gains = dict(best[1])
        for k in rng.choice(list(start), size=k_gains, replace=False):
            gains[k] = float(gains[k] + rng.normal(0, sink_sigma)) if k == "sink" else \
                float(gains[k] * np.exp(rng.normal(0, sigma)))
        safe, ends = score(gains, n, seed)
        if safe > best[0]:
            best = (safe, gains)
            print(it, safe, dict(ends), json.dumps(gains), flush=True)
    print("best", json.dumps(best[1]))
    print(f"check on 1000 rollouts, seed {check_seed}:", score(best[1], 1000, check_seed))


if __name__ == "__main__":
    main(2 if "--round" in sys.argv and sys.argv[-1] == "2" else 1)
