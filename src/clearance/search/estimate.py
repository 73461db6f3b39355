"""``clearance estimate``: how often the controller fails under G, to a target relative error.

``is-ce`` — importance sampling from a proposal adapted by the cross-entropy method: stages of
rollouts from λ·G + (1 − λ)·q (a defensive mixture: every weight g/q ≤ 1/λ), q refitted to the
rollouts below each stage's level with weights g/q (Rubinstein's multi-level method) until
the level reaches failure, then frozen. ``sis-ce`` — the same over the per-step nuisance instead
of ζ (``search/sequential.py``: ζ from G, the dispersion tilted per bin of the state). ``mc`` —
plain sampling from G, the reference.

The estimate uses the rollouts drawn after the proposal was frozen, each with its weight
(the adaptation stages' rollouts are recorded and counted as spent, but their proposals were
still far from the failure region: pooling them in would only add variance); the run stops
once the relative standard error is at or below the target and the diagnostics pass
(``stats.rare_events``), or at the budget. With ``mc`` every rollout counts. The nuisance comes from the seed tree as in
any campaign; each row records its weight and the law it came from, so the estimate can be
recomputed from the ledger (``recompute``) and its rows audited.

The gain is measured, never assumed: the plain-sampling rollouts the same standard error
needs, over the rollouts spent (adaptation included). Where failures are spread over ζ (or
decided by the nuisance, which no proposal over ζ can steer), it is near or below 1, and
the result says so. ``rerun_failures = K`` also says what *any* proposal over ζ could gain:
each failure the estimate used (at most :data:`MAX_RERUN_FAILURES`) is re-run K times at its ζ
with fresh nuisance (new indices of the seed tree: new seeds, noise and per-step draws), and
the fraction that fail again bounds the best proposal's gain (``stats/proposal_gain.py``).
Those rollouts are recorded (``stage`` "rerun") and not counted in the estimate or its gain.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.evidence.records import RolloutResult
from clearance.search import ESTIMATE_METHODS
from clearance.search.runner import (
    SearchCampaign,
    SearchProgress,
    SearchSettings,
    check_budget,
    finished_search,
    margins_of,
)
from clearance.search.samplers import CrossEntropySampler, RandomSampler
from clearance.search.sequential import TiltSampler, movable_bins
from clearance.search.space import SearchSpace
from clearance.stats.proposal_gain import ProposalGain, proposal_gain
from clearance.stats.rare_events import (
    MIN_FAILURES,
    RareEventEstimate,
    importance_sampling_estimate,
    rollouts_for_relative_error,
)

#: Cross-entropy stages before the proposal is frozen even if the level has not reached failure.
MAX_ADAPTATION_STAGES = 6
#: The estimator's revision, part of what a campaign records (a study never reuses an estimate an
#: earlier revision computed): 2 — parameters the cross-entropy method never moved keep G's marginal.
REVISION = 2
#: Defaults: rollouts per stage, interval level, and G's share λ of the defensive mixture.
STAGE_SIZE, CONFIDENCE, DEFENSIVE = 200, 0.95, 0.2
#: Failures re-run at most (each ``rerun_failures`` times) to measure what a proposal over ζ can gain.
MAX_RERUN_FAILURES = 50


@dataclass
class EstimateResult:
    method: str
    target_rse: float
    estimate: RareEventEstimate
    stages: list[dict[str, Any]]
    campaign_id: int
    ledger: str | None
    results: list[RolloutResult] = field(repr=False)
    #: What any proposal over ζ could gain, from re-runs of the failures (None: not measured).
    proposal_gain: ProposalGain | None = None
    #: Rollouts spent re-running failures (not in ``results``' estimate, nor in ``gain``).
    reruns: int = 0

    @property
    def target_reached(self) -> bool:
        rse = self.estimate.relative_standard_error
        return self.estimate.refusal is None and rse is not None and rse <= self.target_rse

    @property
    def spent(self) -> int:
        """Every rollout this estimate computed (all in the ledger), the adaptation stages' too
        (not the re-runs of failures, which measure what a proposal could gain)."""
        return len(self.results)

    @property
    def failures_seen(self) -> int:
        """Failures among every rollout spent (the estimate's own are ``estimate.failures``)."""
        return sum(not r.safe for r in self.results)

    def spending(self) -> str:
        """What was spent, in one phrase: rollouts, failures, stages, and how many the estimate used."""
        adapting = sum(1 for st in self.stages if st.get("adapting"))
        used = self.estimate.rollouts
        return (f"{self.spent} rollouts spent ({self.failures_seen} failures) in {len(self.stages)} stages"
                + (f", {adapting} adapting the proposal" if adapting else "")
                + f"; {used} drawn from the {'frozen proposal' if self.method != 'mc' else 'distribution G'} "
                  "make the estimate")

    @property
    def gain(self) -> float | None:
        """Plain-sampling rollouts for the same standard error per rollout spent, adaptation
        included (about 1 for ``mc``)."""
        plain = self.estimate.plain_rollouts_for_same_error
        return None if plain is None else plain / self.estimate.spent

    def note(self) -> str | None:
        if self.estimate.refusal is not None:
            return f"no estimate: {self.estimate.refusal}"
        gain = self.gain
        dropped = next(((st["stage"], _dropped_why(st["proposal_dropped"])) for st in self.stages
                        if st.get("proposal_dropped")), None)
        possible = self.proposal_gain
        if possible is not None and possible.upper_bound_high < 1.5 and self.method != "sis-ce":
            return (f"no proposal over ζ can gain much here: a failure's ζ fails again in {possible.refail_rate:.1%} of "
                    f"{possible.reruns_each} re-runs with fresh nuisance, so the best proposal gains at most "
                    f"×{possible.upper_bound_high:.2f} — what decides a failure is the nuisance (seeds, noise, per-step draws)")
        if self.method != "mc" and gain is not None and gain < 1.5:
            why = ("the failures are spread over ζ or decided by the nuisance (seeds, noise), where no proposal over ζ "
                   "can concentrate them" if self.method == "is-ce" else
                   "the tilts learned by the adapting stages did not concentrate the failures: what decides them is "
                   "spread over many steps' draws, and tilting enough of them costs more likelihood than it buys")
            return (f"importance sampling gained {'nothing' if gain < 1 else 'little'} over plain sampling here "
                    f"(×{gain:.2f}): {why}" +
                    (f"; the proposal was dropped for G after stage {dropped[0]}: {dropped[1]}"
                     if dropped is not None else ""))
        if not self.target_reached:
            return (f"the budget ended at a relative standard error of {self.estimate.relative_standard_error:.3f}, "
                    f"above the target {self.target_rse:g}")
        return None

    def to_json(self) -> dict[str, Any]:
        """What ``--json`` prints and the search's campaign records as its summary."""
        e = self.estimate
        plain_target = (rollouts_for_relative_error(e.estimate, self.target_rse)
                        if e.estimate is not None and 0 < e.estimate < 1 else None)
        return {"method": self.method, "target_rse": self.target_rse, "target_reached": self.target_reached,
                **e.describe(), "failures_seen": self.failures_seen, "spending": self.spending(),
                "gain": self.gain, "plain_rollouts_for_target": plain_target, "note": self.note(),
                "proposal_gain": self.proposal_gain.describe() if self.proposal_gain is not None else None,
                "rerun_rollouts": self.reruns,
                "stages": self.stages, "campaign_id": self.campaign_id, "ledger": self.ledger}


def _dropped_why(recorded: object) -> str:
    """Why a stage dropped the proposal (``True`` in summaries recorded before reasons were)."""
    return recorded if isinstance(recorded, str) else "it did worse than G"


def check_estimate_options(method: str, target_rse: float, confidence: float, defensive: float = DEFENSIVE) -> None:
    """Refuse, before any rollout, what the estimate cannot use."""
    if method == "subset":
        raise InvalidInputError(expected(
            "method is-ce, sis-ce or mc (subset simulation is not offered: its Markov-chain steps need the outcome to "
            "be a function of ζ, and the nuisance — seeds, noise — makes it not)", method))
    if method not in ESTIMATE_METHODS:
        raise InvalidInputError(expected(f"an estimation method among {list(ESTIMATE_METHODS)}", method))
    for what, value in (("a target relative standard error", target_rse), ("a confidence level", confidence),
                        ("a defensive share of G", defensive)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < 1:
            raise InvalidInputError(expected(f"{what} in (0, 1)", value))


def estimate(s: SearchSettings, *, method: str = "is-ce", target_rse: float = 0.2, budget: int = 20000,
             stage_size: int = STAGE_SIZE, confidence: float = CONFIDENCE, defensive: float = DEFENSIVE,
             rerun_failures: int = 0, progress: SearchProgress = None) -> EstimateResult:
    budget, stage_size = _checked(method, target_rse, confidence, defensive, rerun_failures, budget, stage_size)
    space = SearchSpace.of(s.conditions)
    sampler = _sampler(method, s, space, defensive)
    settings = _recorded(method, target_rse, budget, stage_size, confidence, defensive, rerun_failures)
    with SearchCampaign(s, "estimate", settings) as run:
        results: list[RolloutResult] = []
        failed: list[bool] = []
        log_w: list[float] = []
        stages: list[dict[str, Any]] = []
        adapting, est = method != "mc", None
        while len(results) < budget:
            # The adapting stages' rows stay out even where a stage is G itself (a sequential sampler's
            # first): a plain row's weight 1 beside the proposal's ~1/50 makes one failure the estimate.
            counted = not adapting
            x, batch = _stage(run, sampler, min(stage_size, budget - len(results)), len(stages), counted)
            weights = np.array([float(_search(r)["log_weight"]) for r in batch])
            results.extend(batch)
            if counted:
                failed.extend(not r.safe for r in batch)
                log_w.extend(weights.tolist())
            stage: dict[str, Any] = {"stage": len(stages), "rollouts": len(batch),
                                     "failures": sum(not r.safe for r in batch), "adapting": adapting}
            if adapting:
                adapting = _adapt(sampler, x, batch, margins_of(s.spec, batch), weights, stage)
                if not adapting and isinstance(sampler, TiltSampler) and sampler.level > 0:
                    # Tilts whose level never reached failure are not aimed at it: estimating from them
                    # is a gamble whose loss only shows many failures later.
                    sampler = _dropped(sampler, space, stage, "its level never reached failure")
            stages.append(stage)
            if progress:
                progress(len(results), sum(not r.safe for r in results), budget)
            if not failed:
                continue
            est = importance_sampling_estimate(np.array(failed), np.array(log_w), confidence, spent=len(results))
            stage.update(estimate=est.estimate, relative_standard_error=est.relative_standard_error)
            if not adapting and _worse_than_plain(est):
                sampler = _dropped(sampler, space, stage, "it did worse than G")
            if est.refusal is None and est.relative_standard_error is not None and \
                    est.relative_standard_error <= target_rse:
                break
        return _finish(run, method, target_rse, est, stages, results, rerun_failures, confidence)


def _checked(method: str, target_rse: float, confidence: float, defensive: float, rerun_failures: int,
             budget: int, stage_size: int) -> tuple[int, int]:
    check_estimate_options(method, target_rse, confidence, defensive)
    if isinstance(rerun_failures, bool) or not isinstance(rerun_failures, int) or not 0 <= rerun_failures <= 1000:
        raise InvalidInputError(expected("re-runs per failure from 0 to 1000", rerun_failures))
    return check_budget(budget, least=2), check_budget(stage_size, least=2)


def _dropped(sampler: Sampler, space: SearchSpace, stage: dict[str, Any], why: str) -> Sampler:
    """G for the rest of the estimate in place of an adapted proposal (a plain sampler stays)."""
    if isinstance(sampler, RandomSampler):
        return sampler
    # Each rollout's term is unbiased under the law it came from, so switching the law for the rest
    # keeps the pooled estimate unbiased; G bounds the loss at plain sampling's.
    stage["proposal_dropped"] = why
    return RandomSampler(space, sampler.rng)


def _finish(run: SearchCampaign, method: str, target_rse: float, est: RareEventEstimate | None,
            stages: list[dict[str, Any]], results: list[RolloutResult], rerun_failures: int,
            confidence: float) -> EstimateResult:
    if est is None:  # the budget ended while the proposal was still adapting
        est = importance_sampling_estimate(np.zeros(0, bool), np.zeros(0), confidence, spent=len(results))
    result = EstimateResult(method, target_rse, est, stages, run.id, run.ledger_path, results)
    if rerun_failures and est.estimate is not None and 0 < est.estimate < 1:
        result.proposal_gain, result.reruns = _rerun_failures(run, results, est.estimate, rerun_failures)
    run.finish(result.to_json())
    return result


Sampler = RandomSampler | CrossEntropySampler | TiltSampler


def _sampler(method: str, s: SearchSettings, space: SearchSpace, defensive: float) -> Sampler:
    if method == "mc":
        return RandomSampler(space, s.search_rng())
    if method == "is-ce":
        return CrossEntropySampler(space, s.search_rng(), rarity=0.1, defensive=defensive, weighted=True, shift_z=2.0)
    return TiltSampler(space, s.search_rng(), movable_bins(s.domain, "--method sis-ce"), defensive)


def _stage(run: SearchCampaign, sampler: Sampler, n: int, stage: int, counted: bool
           ) -> tuple[np.ndarray, list[RolloutResult]]:
    """Draw and run one stage of ``n`` rollouts; each row's search record holds its log weight and
    whether it is in the estimate (decided before it is drawn)."""
    common = {"stage": stage, "law": sampler.describe(), "in_estimate": counted}
    if isinstance(sampler, TiltSampler):
        x, steering, moves = sampler.ask(n)
        extras = [{**common, **m} for m in moves]
        return x, run.run([sampler.space.to_conditions(row) for row in x], extras, steering=steering, weigh=sampler.weigh)
    x, lw = sampler.ask(n)
    return x, run.run([sampler.space.to_conditions(row) for row in x], [{**common, "log_weight": float(v)} for v in lw])


def _adapt(sampler: Sampler, x: np.ndarray, batch: list[RolloutResult], margins: np.ndarray, weights: np.ndarray,
           stage: dict[str, Any]) -> bool:
    """One cross-entropy stage of an adapting proposal; whether it adapts on."""
    if isinstance(sampler, CrossEntropySampler):
        sampler.tell(x, margins, weights)
    elif isinstance(sampler, TiltSampler):
        sampler.tell(batch, margins, weights)
    else:
        return False
    stage["level"] = sampler.level
    return sampler.level > 0 and sampler.stages < MAX_ADAPTATION_STAGES


def _rerun_failures(run: SearchCampaign, results: list[RolloutResult], p: float, k: int
                    ) -> tuple[ProposalGain | None, int]:
    """Re-run each failure the estimate used ``k`` times at its ζ with fresh nuisance (the next
    indices of the seed tree), weighted by its draw's g/q; what a proposal over ζ could gain."""
    failures = [r for r in results if not r.safe and _search(r).get("in_estimate")][:MAX_RERUN_FAILURES]
    if not failures:
        return None, 0
    points = [f.conditions for f in failures for _ in range(k)]
    extras = [{"stage": "rerun", "rerun_of": f.index, "law": "rerun of a failure at its ζ", "in_estimate": False}
              for f in failures for _ in range(k)]
    batch = run.run(points, extras)
    refails = [sum(not r.safe for r in batch[j * k:(j + 1) * k]) for j in range(len(failures))]
    weights = [math.exp(float(_search(f).get("log_weight", 0.0))) for f in failures]
    return proposal_gain(p, refails, k, weights), len(batch)


def _search(row: RolloutResult) -> dict[str, Any]:
    return ((row.extra or {}).get("search") or {})


def _worse_than_plain(est: RareEventEstimate) -> bool:
    """The frozen proposal's rollouts are worth fewer plain ones than they are (with enough
    failures to say so): it does worse than G itself."""
    plain = est.plain_rollouts_for_same_error
    return est.failures >= MIN_FAILURES and plain is not None and plain < est.rollouts


def _recorded(method: str, target_rse: float, budget: int, stage_size: int, confidence: float, defensive: float,
              rerun_failures: int = 0) -> dict[str, Any]:
    recorded = {"method": method, "target_rse": target_rse, "budget": budget, "stage_size": stage_size,
                "confidence": confidence, "defensive": defensive if method != "mc" else None, "revision": REVISION}
    if rerun_failures:  # absent when 0: an estimate recorded before re-runs existed is the same estimate
        recorded["rerun_failures"] = rerun_failures
    return recorded


def estimate_summary(s: SearchSettings, *, method: str = "is-ce", target_rse: float = 0.2, budget: int = 20000,
                     rerun_failures: int = 0) -> dict[str, Any]:
    """``estimate(...).to_json()``, or the summary of the same estimate already in the ledger."""
    done = finished_search(s, "estimate", _recorded(method, target_rse, budget, STAGE_SIZE, CONFIDENCE, DEFENSIVE,
                                                    rerun_failures))
    return done if done is not None else estimate(s, method=method, target_rse=target_rse, budget=budget,
                                                  rerun_failures=rerun_failures).to_json()


def recompute(results: Iterable[RolloutResult], confidence: float = 0.95) -> RareEventEstimate:
    """The estimate again from recorded rows (their failure flags and recorded log weights;
    the rows drawn while the proposal adapted are not in it)."""
    rows = [r for r in results if _search(r).get("in_estimate")]
    weights = [_search(r).get("log_weight") for r in rows]
    if any(not isinstance(w, (int, float)) or isinstance(w, bool) or math.isnan(w) for w in weights):
        raise InvalidInputError(expected("rows of an estimate campaign, each with its log weight", "a row without"))
    return importance_sampling_estimate(np.array([not r.safe for r in rows], dtype=bool),
                                        np.array(weights, dtype=float), confidence, spent=len(list(results)))
