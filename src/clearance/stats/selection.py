"""Choosing among k candidates with a family-wise guarantee (beyond the paper).

**The guarantee.** Each candidate j is judged by its own sequential rule, whose exact
false-approval rate at p0 is f (the forward programme). Whatever the allocation does —
give j its next rollouts now, later, or never — j can only be approved if the rule, run on
j's own outcome sequence (rollout i of j is a fixed function of its seed), crosses the
approval boundary before the rejection boundary: pausing or stopping j can remove that
event, never create it. So P(j approved) ≤ f for any j with p_j ≤ p0, and by the union
bound (which needs no independence between candidates, so common seeds are allowed)

    P(approve any candidate whose p < p0) ≤ k f ≤ α   when f ≤ α / k.

``family_wise_bound`` gives k·f from the exact f. With the candidates' number unknown in
advance (checkpoints arriving during training), candidate j (from 1) gets α_j = α / (j (j+1)),
and Σ_j α_j ≤ α for any number of them (``spending_alpha``).

**The allocation.** The next rollouts go to the candidate most likely to be approved per
rollout spent: P(approve | its evidence) / E[further rollouts], both from the Beta-binomial
predictive of its rule (``predictive.py``), cached by (S, n) since every candidate shares
one rule. A candidate whose predictive P(approve) falls below ``hopeless`` is set aside (it
may still be approved later by a resume with a looser threshold: setting aside only stops,
which the guarantee allows). Ties go to the lowest index, so the order is deterministic.

``--goal best``: after an approval, rollouts go to the undecided candidate most likely to
be the best (P(best) over every candidate's posterior, ``ranking.py``), until an approved
candidate is the best with posterior probability ≥ the threshold, or nothing is left to
sample.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_open_unit
from clearance.stats.operating import false_approval_rate
from clearance.stats.posterior import BetaPrior
from clearance.stats.predictive import predictive_probability
from clearance.stats.ranking import probability_best
from clearance.stats.rules import Decision, DecisionRule

GOALS = ("first", "best")
#: Predictive P(approve) below which a candidate is set aside.
HOPELESS = 0.01


def per_candidate_alpha(alpha: float, candidates: int) -> float:
    """α / k: the false-approval rate each candidate's rule is designed for (Bonferroni).

    >>> per_candidate_alpha(0.05, 10)
    0.005
    """
    return check_open_unit("alpha", alpha) / check_count("candidates", candidates, minimum=1)


def spending_alpha(alpha: float, j: int) -> float:
    """α / (j (j + 1)) for the j-th candidate (j ≥ 1): the shares sum to α·(1 − 1/(J+1)) < α.

    >>> [round(spending_alpha(0.05, j), 6) for j in (1, 2, 3)]
    [0.025, 0.008333, 0.004167]
    """
    j = check_count("candidate number", j, minimum=1)
    return check_open_unit("alpha", alpha) / (j * (j + 1))


def family_wise_bound(rule: DecisionRule, candidates: int) -> float:
    """k × the rule's exact false-approval rate (capped at 1): the bound on approving any unfit one."""
    return min(1.0, check_count("candidates", candidates, minimum=1) * false_approval_rate(rule))


@dataclass
class CandidateEvidence:
    """What the allocation knows of one candidate: its in-order evidence and where it stands."""

    successes: int = 0
    trials: int = 0
    decision: Decision = Decision.CONTINUE
    set_aside: bool = False

    @property
    def open(self) -> bool:
        return self.decision is Decision.CONTINUE and not self.set_aside


class Allocation:
    """Which candidate gets the next rollouts (see the module docstring); pure and deterministic."""

    def __init__(self, rule: DecisionRule, goal: str = "first", best_threshold: float = 0.9,
                 hopeless: float = HOPELESS, prior: BetaPrior | None = None, batch: int = 10) -> None:
        if goal not in GOALS:
            raise InvalidInputError(expected(f"a goal among {list(GOALS)}", goal))
        self.rule, self.goal = rule, goal
        self.best_threshold = check_open_unit("best threshold", best_threshold)
        self.hopeless = float(hopeless)
        self.prior = prior or getattr(rule, "prior", None) or BetaPrior()
        self.batch = check_count("batch", batch, minimum=1)
        self._predictive = functools.lru_cache(maxsize=None)(self._predict)

    def _predict(self, successes: int, trials: int) -> tuple[float, float]:
        pp = predictive_probability(self.rule, successes, trials, prior=self.prior)
        return pp.approve, pp.expected_additional_rollouts

    def predictive_approve(self, c: CandidateEvidence) -> float:
        return self._predictive(c.successes, c.trials)[0]

    def expected_further(self, c: CandidateEvidence) -> float:
        """Expected rollouts until ``c``'s rule decides (0 once it has)."""
        return 0.0 if not c.open else self._predictive(c.successes, c.trials)[1]

    def boundary_after(self, trials: int) -> int:
        """Where the turn that ``trials`` is in ends: turns end at 1, 2, 4, 8, … (doubling) and then
        every ``batch`` — a hopeless candidate costs a rollout or two, a good one few turns."""
        b = 1
        while b <= trials:
            b += min(b, self.batch)
        return b

    def turn(self, c: CandidateEvidence) -> int:
        """Rollouts in ``c``'s next turn: up to the next turn boundary."""
        return self.boundary_after(c.trials) - c.trials

    def _mid_turn(self, trials: int) -> bool:
        return trials > 0 and self.boundary_after(trials - 1) != trials

    def set_aside_hopeless(self, candidates: list[CandidateEvidence]) -> None:
        for c in candidates:
            if c.open and c.trials < self.rule.max_rollouts and self.predictive_approve(c) < self.hopeless:
                c.set_aside = True

    def probability_best(self, candidates: list[CandidateEvidence]) -> np.ndarray:
        a = np.array([self.prior.alpha + c.successes for c in candidates], dtype=float)
        b = np.array([self.prior.beta + c.trials - c.successes for c in candidates], dtype=float)
        return probability_best(a, b)

    def chosen(self, candidates: list[CandidateEvidence]) -> int | None:
        """The approved candidate selection would deploy now (by P(best)), or None."""
        approved = [j for j, c in enumerate(candidates) if c.decision is Decision.APPROVE]
        if len(approved) <= 1:  # nothing to rank (P(best) over every candidate costs K integrals)
            return approved[0] if approved else None
        best = self.probability_best(candidates)
        return max(approved, key=lambda j: (best[j], -j))

    def finished(self, candidates: list[CandidateEvidence]) -> bool:
        """The goal is met, or no candidate is left to sample."""
        j = self.chosen(candidates)
        if j is not None and (self.goal == "first" or self.probability_best(candidates)[j] >= self.best_threshold):
            return True
        return self.next(candidates) is None

    def next(self, candidates: list[CandidateEvidence]) -> int | None:
        """The candidate to give the next rollouts to, or None when none is open."""
        self.set_aside_hopeless(candidates)
        open_ = [j for j, c in enumerate(candidates) if c.open and c.trials < self.rule.max_rollouts]
        if not open_:
            return None
        # A turn a budget cut short is finished first: a resumed selection then makes the choices,
        # at the same evidence, that one run without the interruption makes.
        unfinished = [j for j in open_ if self._mid_turn(candidates[j].trials)]
        if unfinished:
            return unfinished[0]
        if self.goal == "best" and self.chosen(candidates) is not None:
            best = self.probability_best(candidates)
            return max(open_, key=lambda j: (best[j], -j))

        def per_rollout(j: int) -> float:
            approve, further = self._predictive(candidates[j].successes, candidates[j].trials)
            return approve / max(further, 1.0)

        return max(open_, key=lambda j: (per_rollout(j), -j))


OutcomeSource = Callable[[int, int, int], np.ndarray]


def simulate_selection(allocation: Allocation, candidates: int, outcomes: OutcomeSource,
                       budget: int | None = None) -> tuple[int | None, list[CandidateEvidence], int]:
    """The selection a campaign run would make, on given outcome streams, without the engine.

    ``outcomes(j, start, stop)`` returns candidate j's outcomes start … stop − 1 (1 safe) — the
    calibration domain's draws, say. Turns, stops and decisions are those of ``clearance
    select`` (each turn adds ``Allocation.turn`` in-order outcomes, up to the rule's decision);
    the rollouts counted are those the decisions used. Returns (chosen, evidence, rollouts).
    """
    rule = allocation.rule
    th = rule.thresholds()
    evidence = [CandidateEvidence() for _ in range(candidates)]
    used = 0
    while not allocation.finished(evidence) and (budget is None or used < budget):
        j = allocation.next(evidence)
        if j is None:  # pragma: no cover - finished() says so first
            break
        e = evidence[j]
        room = allocation.turn(e) if budget is None else min(allocation.turn(e), budget - used)
        stop = min(e.trials + room, rule.max_rollouts)
        s = e.successes + np.cumsum(outcomes(j, e.trials, stop), dtype=np.int64)
        n = np.arange(e.trials + 1, stop + 1)
        decided = np.flatnonzero((s >= th.approve_min[n]) | (s <= th.reject_max[n]))
        end = int(decided[0]) + 1 if decided.size else s.size
        trials, successes = int(n[end - 1]), int(s[end - 1])
        evidence[j] = CandidateEvidence(successes, trials, rule.decide(successes, trials))
        used += end
    return allocation.chosen(evidence), evidence, used
