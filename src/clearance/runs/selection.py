"""Which candidate to deploy: k validation campaigns run a few rollouts at a time (``clearance select``).

Every candidate is judged by one rule whose exact false-approval rate is ≤ α / k (by
default the optimal boundary table, ``clearance design --family optimal`` at α / k), so the
family-wise bound k·f ≤ α holds whatever the allocation (``stats/selection.py``). The
allocation gives rollouts (1, 1, 2, 4, … up to ``batch`` a turn) to the candidate most likely
to be approved per rollout; each candidate's rollouts go to its own campaign in the ledger, paused between
turns, so a select resumes from the ledger like a validate (the same candidates, rule and
seed find their campaigns again).

Seeds: by default every candidate's campaign has the same master seed — rollout i of every
candidate meets the same operating condition and noise (common random numbers), which
makes their comparison sharper. The union bound needs no independence, so the guarantee
is the same; ``independent_seeds`` gives candidate j a master seed of its own (as
repeated independent campaigns need).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from clearance.campaign import CampaignSettings, identity_of, run_campaign
from clearance.conditions import ConditionDistribution
from clearance.domains.base import Domain
from clearance.errors import InvalidInputError, expected
from clearance.evidence.ledger import Ledger
from clearance.evidence.matching import find_matching
from clearance.policies.base import LoadedController
from clearance.rollout.seeds import candidate_master_seed
from clearance.safety import SafetySpec
from clearance.stats import Decision, PosteriorRule, false_approval_rate, operating_characteristics
from clearance.stats.selection import GOALS, Allocation, CandidateEvidence, family_wise_bound, per_candidate_alpha


@dataclass
class SelectSettings:
    candidates: list[LoadedController]
    domain: Domain
    conditions: ConditionDistribution
    spec: SafetySpec
    alpha: float = 0.05
    p0: float = 0.95
    p1: float = 0.99
    power: float = 0.8
    #: The candidates' N_max for the designed rule (the optimal table's horizon).
    horizon: int = 1000
    #: A rule to judge every candidate by instead (its k·f is then the bound, and must be ≤ α).
    rule: PosteriorRule | None = None
    goal: str = "first"
    best_threshold: float = 0.9
    budget: int | None = None
    batch: int = 10
    ledger: str | Path | None = None
    master_seed: int = 0
    independent_seeds: bool = False
    workers: int | None = None
    backend: Any = None
    domain_ref: str | None = None

    def __post_init__(self) -> None:
        if not self.candidates:
            raise InvalidInputError(expected("at least one candidate", "none"))
        names = [c.name for c in self.candidates]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise InvalidInputError(expected("candidates with distinct names", dupes[0]))
        # A candidate's campaign is found again by its identity: two with one identity would
        # share (or swap) their evidence on resume, and one controller counted twice in k.
        seen: dict[str, str] = {}
        for c in self.candidates:
            if c.sha256 in seen:
                raise InvalidInputError(expected("candidates that are distinct controllers",
                                                 f"{seen[c.sha256]} and {c.name} with one identity (sha256 {c.sha256[:16]}…)"))
            seen[c.sha256] = c.name
        if self.goal not in GOALS:
            raise InvalidInputError(expected(f"a goal among {list(GOALS)}", self.goal))
        if self.batch < 1 or (self.budget is not None and self.budget < 1):
            raise InvalidInputError(expected("--batch ≥ 1 and --budget ≥ 1", (self.batch, self.budget)))


def candidate_rule(s: SelectSettings) -> tuple[PosteriorRule, str]:
    """The rule every candidate is judged by, and how its bound comes about."""
    k = len(s.candidates)
    if s.rule is not None:
        return s.rule, "the given rule for every candidate; bound k × its exact false-approval rate"
    from clearance.stats import optimal_test

    share = per_candidate_alpha(s.alpha, k)
    design = optimal_test(p0=s.p0, alpha=share, p1=s.p1, power=s.power, max_rollouts=s.horizon)
    power = "" if design.feasible else f" (power {design.power:.3f} < {s.power:g}: the horizon is short for α/k)"
    return design.rule, (f"Bonferroni: each candidate's rule is the optimal boundary table for α/k = {share:.3g}"
                         f"{power}; P(approve any unfit) ≤ k × its exact false-approval rate")


def run_selection(s: SelectSettings, log: Callable[[str], None] = lambda m: None) -> SelectionResult:
    """Run the selection to its goal, the budget's end, or no candidate left open."""
    t0 = time.perf_counter()
    rule, method = candidate_rule(s)
    k = len(s.candidates)
    bound = family_wise_bound(rule, k)  # k × the exact false-approval rate of the one rule
    if bound > s.alpha + 1e-15:
        raise InvalidInputError(expected(f"a rule whose false-approval rate × {k} candidates ≤ alpha = {s.alpha:g}",
                                         f"{bound:.4g} (design one for α/k: clearance design --alpha {s.alpha / k:.3g})"))
    allocation = Allocation(rule, s.goal, s.best_threshold, batch=s.batch)
    with tempfile.TemporaryDirectory() as tmp:
        ledger = Path(s.ledger) if s.ledger is not None else Path(tmp) / "select.sqlite"
        turns = _Turns(s, rule, ledger)
        evidence = [turns.resume(j) for j in range(k)]
        while not allocation.finished(evidence):
            if s.budget is not None and turns.spent >= s.budget:
                break
            j = allocation.next(evidence)
            if j is None:  # pragma: no cover - finished() says so first
                break
            room = allocation.turn(evidence[j])
            room = room if s.budget is None else min(room, s.budget - turns.spent)
            evidence[j] = turns.run(j, evidence[j].trials + room)
            log(_turn_line(s.candidates[j].name, evidence[j], turns.spent))
        result = _result(s, rule, method, bound, allocation, evidence, turns)
    return replace(result, ledger=None if s.ledger is None else str(s.ledger), wall_seconds=time.perf_counter() - t0)


def every_to_a_decision(s: SelectSettings) -> int:
    """Run every candidate's campaign in ``s.ledger`` on to its rule's decision — the same rule and
    seeds, the selection's rollouts reused as their prefix — and return the rollouts all of them
    hold then: what validating every candidate to a decision costs (``bench/selection.py``)."""
    if s.ledger is None:
        raise InvalidInputError(expected("the selection's ledger", "none"))
    rule, _ = candidate_rule(s)
    turns = _Turns(s, rule, Path(s.ledger))
    total = 0
    for j in range(len(s.candidates)):
        turns.resume(j)
        settings = turns.settings(j)
        if j in turns.campaign_ids:
            settings.resume, settings.campaign_id = True, turns.campaign_ids[j]
        total += run_campaign(settings).result.rollouts_computed
    return total


@dataclass
class _Turns:
    """The candidates' campaigns in the ledger: found again, run a turn, counted."""

    s: SelectSettings
    rule: PosteriorRule
    ledger: Path
    campaign_ids: dict[int, int] = field(default_factory=dict)
    computed: dict[int, int] = field(default_factory=dict)

    @property
    def spent(self) -> int:
        return sum(self.computed.values())

    def settings(self, j: int, stop_after: int | None = None) -> CampaignSettings:
        s = self.s
        seed = candidate_master_seed(s.master_seed, j) if s.independent_seeds else s.master_seed
        return CampaignSettings(domain=s.domain, controller=s.candidates[j], conditions=s.conditions, spec=s.spec,
                                rule=self.rule, master_seed=seed, workers=s.workers, ledger=self.ledger,
                                backend=s.backend, domain_ref=s.domain_ref, stop_after=stop_after)

    def resume(self, j: int) -> CandidateEvidence:
        """Candidate j's evidence already in the ledger (none: a fresh candidate)."""
        if not self.ledger.exists():
            return CandidateEvidence()
        with Ledger(self.ledger) as led:
            match = find_matching(led, identity_of(self.settings(j)))
            if match is None:
                return CandidateEvidence()
            self.campaign_ids[j] = match.id
            self.computed[j] = led.count(match.id)
        return _evidence((match.summary or {}))

    def run(self, j: int, stop_after: int) -> CandidateEvidence:
        settings = self.settings(j, stop_after=min(stop_after, self.rule.max_rollouts))
        if j in self.campaign_ids:
            settings.resume, settings.campaign_id = True, self.campaign_ids[j]
        result = run_campaign(settings).result
        if result.campaign_id is not None:
            self.campaign_ids[j] = result.campaign_id
        self.computed[j] = result.rollouts_computed
        return CandidateEvidence(result.successes, result.trials, Decision(result.decision))


def _evidence(payload: dict[str, Any]) -> CandidateEvidence:
    decision = Decision(payload.get("decision", "continue"))
    return CandidateEvidence(int(payload.get("successes", 0)), int(payload.get("trials", 0)), decision)


def _turn_line(name: str, c: CandidateEvidence, spent: int) -> str:
    return f"{name}: S {c.successes}/{c.trials} → {c.decision.value} ({spent} rollouts so far)"


@dataclass(frozen=True)
class CandidateResult:
    """One candidate at the selection's end: its evidence, decision and chance of being the best."""

    name: str
    successes: int
    trials: int
    #: q = P(p ≥ p0 | its evidence) (None: never sampled).
    approval_probability: float | None
    decision: str
    set_aside: bool
    probability_best: float
    rollouts_computed: int
    campaign_id: int | None

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "successes": self.successes, "trials": self.trials,
                "approval_probability": self.approval_probability, "decision": self.decision,
                "set_aside": self.set_aside, "probability_best": self.probability_best,
                "rollouts_computed": self.rollouts_computed, "campaign_id": self.campaign_id}


@dataclass(frozen=True)
class SelectionResult:
    """Which candidate to deploy, with the family-wise guarantee that made it safe to ask (``clearance
    select``): ``to_json()`` is the object ``--json`` prints."""

    decision: str
    goal: str
    #: The approved candidate's name (None: none approved).
    chosen: str | None
    domain: str
    conditions: str
    spec: str
    candidates: tuple[CandidateResult, ...]
    total_rollouts: int
    #: What validating every candidate to a decision would take (an expectation, not a measurement).
    expected_rollouts_to_decide_all: float
    saving: float | None
    #: method, candidates, alpha, per_candidate_false_approval_rate, family_wise_bound.
    guarantee: dict[str, Any]
    rule: dict[str, Any]
    seeds: str
    master_seed: int
    budget: int | None
    batch: int
    best_threshold: float | None
    budget_exhausted: bool
    ledger: str | None = None
    wall_seconds: float = 0.0

    @property
    def family_wise_bound(self) -> float:
        """P(approve any candidate with p < p0) ≤ this."""
        return float(self.guarantee["family_wise_bound"])

    def to_json(self) -> dict[str, Any]:
        return {"decision": self.decision, "goal": self.goal, "chosen": self.chosen, "domain": self.domain,
                "conditions": self.conditions, "spec": self.spec, "candidates": [c.to_json() for c in self.candidates],
                "total_rollouts": self.total_rollouts,
                "expected_rollouts_to_decide_all": self.expected_rollouts_to_decide_all, "saving": self.saving,
                "guarantee": dict(self.guarantee), "rule": dict(self.rule), "seeds": self.seeds,
                "master_seed": self.master_seed, "budget": self.budget, "batch": self.batch,
                "best_threshold": self.best_threshold, "budget_exhausted": self.budget_exhausted,
                "ledger": self.ledger, "wall_seconds": self.wall_seconds}


def _result(s: SelectSettings, rule: PosteriorRule, method: str, bound: float, allocation: Allocation,
            evidence: list[CandidateEvidence], turns: _Turns) -> SelectionResult:
    chosen = allocation.chosen(evidence)
    best = allocation.probability_best(evidence)
    rows = tuple(CandidateResult(c.name, e.successes, e.trials,
                                 float(rule.statistic(e.successes, e.trials)) if e.trials else None,
                                 e.decision.value, e.set_aside, float(best[j]), turns.computed.get(j, 0),
                                 turns.campaign_ids.get(j))
                 for j, (c, e) in enumerate(zip(s.candidates, evidence)))
    # What validating every candidate to a decision would take (an expectation, not a measurement):
    # the rollouts each has, plus its predictive's expected rest while undecided; a candidate not
    # yet sampled costs what the rule expects at the capability it is designed to approve, E[N | p1].
    at_p1 = float(operating_characteristics(rule, [s.p1]).expected_rollouts[0])
    to_decide_all = sum(at_p1 if e.trials == 0 else
                        e.trials + allocation.expected_further(CandidateEvidence(e.successes, e.trials))
                        for e in evidence)
    if all(e.decision is Decision.REJECT or e.set_aside for e in evidence):
        decision = "reject"
    else:
        decision = "approve" if chosen is not None else "continue"
    return SelectionResult(
        decision=decision, goal=s.goal, chosen=None if chosen is None else s.candidates[chosen].name,
        domain=s.domain_ref or s.domain.name, conditions=s.conditions.name, spec=s.spec.name, candidates=rows,
        total_rollouts=turns.spent, expected_rollouts_to_decide_all=to_decide_all,
        saving=(1.0 - turns.spent / to_decide_all) if to_decide_all > 0 else None,
        guarantee={"method": method, "candidates": len(s.candidates), "alpha": s.alpha,
                   "per_candidate_false_approval_rate": false_approval_rate(rule), "family_wise_bound": bound},
        rule=rule.describe(), seeds="independent per candidate" if s.independent_seeds else "common",
        master_seed=s.master_seed, budget=s.budget, batch=s.batch,
        best_threshold=s.best_threshold if s.goal == "best" else None,
        budget_exhausted=s.budget is not None and turns.spent >= s.budget and chosen is None)


__all__ = ["CandidateResult", "SelectSettings", "SelectionResult", "candidate_rule", "every_to_a_decision", "run_selection"]
