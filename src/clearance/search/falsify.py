"""``clearance falsify``: search G's support for operating conditions under which the spec fails.

The objective is the rollout's safety margin (``SafetySpec.margin``: each constraint's signed
distance to its limit, in units of its bound; the smallest of them), so the search is guided
toward failure before the first failure appears. The budget is spent in generations: a
sampler (``samplers``) proposes one, the rollouts run on the backend with their nuisance from
the seed tree, their margins go back to the sampler. Every rollout is a row of a *search
campaign* (never approval evidence). The result: failures found and their rate, the modes
(``modes``), each with its most likely member under G and the command that replays it, the
progress over the budget, and a stress distribution concentrated on the failure region.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from clearance.conditions import ConditionDistribution, TruncatedNormal
from clearance.domains.nuisance import MAX_TILT
from clearance.errors import InvalidInputError, expected
from clearance.evidence.records import RolloutResult
from clearance.rollout.seeds import SEARCH_STREAM
from clearance.search.modes import FailureMode, failure_modes
from clearance.search.runner import (
    SearchCampaign,
    SearchProgress,
    SearchSettings,
    check_budget,
    finished_search,
    margins_of,
)
from clearance.search.samplers import METHODS, CrossEntropySampler, cma_population, make_sampler
from clearance.search.sequential import TiltSampler, movable_bins
from clearance.search.space import SearchSpace


@dataclass(frozen=True)
class FalsifyStep:
    """The search after one generation: rollouts and failures so far, and this generation's."""

    generation: int
    rollouts: int
    failures: int
    generation_failures: int
    lowest_margin: float
    median_margin: float


@dataclass
class FalsifyResult:
    method: str
    budget: int
    results: list[RolloutResult] = field(repr=False)
    modes: list[FailureMode]
    progress: list[FalsifyStep]
    stress: ConditionDistribution | None
    campaign_id: int
    ledger: str | None
    #: Whether the per-step nuisance was moved too (``--move-nuisance``).
    moved_nuisance: bool = False

    @property
    def failures(self) -> int:
        return sum(not r.safe for r in self.results)

    def replay_command(self, index: int) -> str | None:
        if self.ledger is None:
            return None
        return f"clearance replay {self.ledger} --campaign {self.campaign_id} --index {index} --out rollout-{index}.gif"

    def to_json(self) -> dict[str, Any]:
        """What ``--json`` prints and the search's campaign records as its summary."""
        n = len(self.results)
        return {
            "method": self.method, "budget": self.budget, "rollouts": n, "failures": self.failures,
            "moved_nuisance": self.moved_nuisance,
            "failures_per_1000": 1000.0 * self.failures / n if n else 0.0,
            "modes": [{**m.describe(), "replay": self.replay_command(m.representative)} for m in self.modes],
            "progress": [asdict(step) for step in self.progress],
            "stress_conditions": self.stress.describe() if self.stress is not None else None,
            "campaign_id": self.campaign_id, "ledger": self.ledger,
        }


def generation_size(method: str, budget: int, dim: int) -> int:
    """Rollouts per generation: CMA-ES's population (``cma_population``); twenty generations
    for the others (each cross-entropy stage refits on a twentieth of the budget), 50 to 200
    (a cross-entropy stage fits on its ten lowest margins at least: fewer rows would be all elite)."""
    if method == "cma":
        return min(cma_population(dim, budget), budget)
    return int(min(max(budget // 20, 50), 200, budget))


def falsify(s: SearchSettings, *, method: str = "thompson", budget: int = 1000, population: int | None = None,
            move_nuisance: bool = False, progress: SearchProgress = None) -> FalsifyResult:
    """Search ζ by ``method``; with ``move_nuisance`` the per-step nuisance too (``search/sequential.py``:
    every rollout's dispersion tilted toward the lowest margins found so far)."""
    if method not in METHODS:
        raise InvalidInputError(expected(f"a search method among {list(METHODS)}", method))
    budget = check_budget(budget, least=2)
    space = SearchSpace.of(s.conditions)
    size = population or generation_size(method, budget, space.dim)
    if isinstance(size, bool) or not 2 <= size <= budget:
        raise InvalidInputError(expected(f"a generation size in [2, {budget}]", size))
    sampler = make_sampler(method, space, s.search_rng(), size, budget)
    stress = _nuisance_stress(s, space) if move_nuisance else None
    with SearchCampaign(s, "falsify", _recorded(method, budget, size, move_nuisance)) as run:
        results: list[RolloutResult] = []
        steps: list[FalsifyStep] = []
        while len(results) < budget:
            n = min(size, budget - len(results))
            x, _ = sampler.ask(n)
            law = sampler.describe()
            points = [space.to_conditions(row) for row in x]
            extras = [{"generation": len(steps), "law": law} for _ in points]
            steering = None
            if stress is not None:
                steering, moves = stress.steer(n)
                extras = [{**e, **{k: m[k] for k in ("proposal", "drawn_from")}} for e, m in zip(extras, moves)]
            batch = run.run(points, extras, steering=steering)
            margins = margins_of(s.spec, batch)
            sampler.tell(x, margins)
            if stress is not None:
                stress.tell(batch, margins)
            results.extend(batch)
            failures = sum(not r.safe for r in results)
            steps.append(FalsifyStep(len(steps), len(results), failures, sum(not r.safe for r in batch),
                                     float(margins.min()), float(np.median(margins))))
            if progress:
                progress(len(results), failures, budget)
        result = FalsifyResult(method, budget, results, failure_modes(space, s.spec, results), steps,
                               stress_distribution(space, sampler, results), run.id, run.ledger_path,
                               moved_nuisance=move_nuisance)
        run.finish({k: v for k, v in result.to_json().items() if k not in ("modes",)} |
                   {"modes": [{k: v for k, v in m.describe().items() if k != "members"} for m in result.modes]})
    return result


def _recorded(method: str, budget: int, size: int, move_nuisance: bool = False) -> dict[str, Any]:
    """The search's settings as its campaign records them (its identity beside G, controller, seed;
    ``move_nuisance`` only when set, so a search recorded before it existed is the same search)."""
    return {"method": method, "budget": budget, "generation_size": size} | (
        {"move_nuisance": True} if move_nuisance else {})


def _nuisance_stress(s: SearchSettings, space: SearchSpace) -> TiltSampler:
    bins = movable_bins(s.domain, "--move-nuisance")
    # Its own branch of the search stream: the ζ proposals draw exactly what they draw without it.
    rng = np.random.default_rng(np.random.SeedSequence(s.master_seed, spawn_key=(SEARCH_STREAM, 1)))
    return TiltSampler(space, rng, bins, defensive=0.0, limit=MAX_TILT)


def falsify_summary(s: SearchSettings, *, method: str = "thompson", budget: int = 1000) -> dict[str, Any]:
    """``falsify(...).to_json()``, or the summary of the same search already finished in the
    ledger (the study's way: nothing it ran before runs again)."""
    size = generation_size(method, budget, SearchSpace.of(s.conditions).dim)
    done = finished_search(s, "falsify", _recorded(method, budget, size))
    return done if done is not None else falsify(s, method=method, budget=budget).to_json()


def stress_distribution(space: SearchSpace, sampler: object, results: list[RolloutResult]
                        ) -> ConditionDistribution | None:
    """The cross-entropy method's final proposal; for the other methods, a product of truncated
    normals fitted to the failures found (their mean and spread, kept inside G's support).
    None when fewer than two failures were found (nothing to concentrate on)."""
    failed = [r for r in results if not r.safe]
    if len(failed) < 2:
        return None
    if isinstance(sampler, CrossEntropySampler) and sampler.adapted:
        return sampler.proposal()
    x = space.values([r.conditions for r in failed])
    _, g_std = space.mean_std()
    low, high = space.bounds()
    marginals = dict(space.distribution.marginals)
    for j, k in enumerate(space.names):
        lo = low[j] if np.isfinite(low[j]) else x[:, j].min() - 4 * g_std[j]
        hi = high[j] if np.isfinite(high[j]) else x[:, j].max() + 4 * g_std[j]
        std = max(float(np.std(x[:, j], ddof=1)), 0.02 * float(g_std[j]))
        marginals[k] = TruncatedNormal(float(np.mean(x[:, j])), std, float(lo), float(hi))
    return ConditionDistribution(f"{space.distribution.name}-stress", marginals)
