"""One validation campaign: rollout engine + decision rule + evidence ledger.

Outcomes enter the decision in index order, whatever order the workers finish in
(sec:sequential, eq:stopping_time); rollouts finished after the stopping time are kept
in the ledger and never change the decision. A rollout that errored counts as unsafe
(``on_error = "fail"``) or stops the campaign (``"abort"``), never silently dropped.
"""

from __future__ import annotations

import sqlite3
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from clearance import __version__
from clearance.campaign.result import TrajectoryPoint, ValidationResult
from clearance.campaign.settings import CampaignSettings, RunSettings, check_isolation, identity_of
from clearance.errors import (
    ConfigError,
    ControllerLoadError,
    DomainError,
    LedgerError,
    RuntimeFailure,
    expected,
)
from clearance.evidence.campaigns import REGIME_KEY
from clearance.evidence.ledger import Ledger
from clearance.evidence.matching import find_resumable
from clearance.evidence.records import RolloutResult
from clearance.policies.loader import match_forward
from clearance.rollout.backend import checked_results
from clearance.rollout.engine import RolloutTask
from clearance.rollout.local import LocalBackend
from clearance.rollout.seeds import check_seeds
from clearance.stats import Decision, PosteriorRule, run_sequential
from clearance.stats.boundary import earliest_stop
from clearance.stats.hierarchical import RegimeRule
from clearance.stats.regime_sequential import RegimeWalk, block_after, block_start, next_look
from clearance.stats.sequential import campaign_decision, stops

__all__ = ["CampaignSettings", "CampaignSummary", "Progress", "RunSettings", "check_isolation", "identity_of",
           "run_campaign", "software_versions"]


@dataclass
class Progress:
    """Evidence after the last in-order rollout (what a progress bar shows)."""

    n: int
    successes: int
    failures: int
    approval_probability: float
    decision: str
    computed: int
    max_rollouts: int


#: Called with the in-order evidence after each rollout arrives (the CLI's progress bar or line).
ProgressCallback = Callable[[Progress], None] | None


@dataclass
class CampaignSummary:
    """A finished (or paused) campaign: its typed result and every rollout computed."""

    result: ValidationResult
    results: list[RolloutResult] = field(repr=False)

    @property
    def decision(self) -> str:
        return self.result.decision

    @property
    def payload(self) -> dict[str, Any]:
        """The result as JSON (``ValidationResult.to_json``): a fresh dict, for readers of JSON."""
        return self.result.to_json()


def software_versions() -> dict[str, str]:
    """What the campaign ran with: versions, the machine, and the box user code ran in."""
    from clearance._child import box_isolation
    from clearance._machine import library_versions

    return {"clearance": __version__, **library_versions(), "isolation": box_isolation().describe()}


#: So many rollouts in a row whose every controller call failed is a configuration mistake
#: (an SB3 model without ``predict``'s shape, a missing dependency), exit 2 — not a reject.
EVERY_CALL_FAILED = 8


def _controller_failed(result: RolloutResult) -> bool:
    """The rollout ended because the controller raised or gave an unusable action at its first step."""
    error = result.error or ""
    return result.errored and result.length == 0 and error.startswith("controller ")


def _check_resumable_identity(controller: Any) -> None:
    """A module adapter's identity is its source file unless it declares the files it reads:
    resuming it could finish a campaign on another model's evidence, so it is refused."""
    if getattr(controller, "kind", None) == "module" and controller.options.get("identity") != "declared":
        raise ControllerLoadError(expected(
            "a module:callable controller that declares its identity to --resume (module attribute "
            "CLEARANCE_IDENTITY = ['policy.onnx', …] or a digest string)",
            f"{controller.source} declaring none (its identity is its source file only)"))


def run_campaign(s: CampaignSettings, progress: ProgressCallback = None) -> CampaignSummary:
    t_start = time.perf_counter()
    ledger_path = str(s.ledger) if s.ledger is not None else ":memory:"
    ledger = Ledger(ledger_path, create=not s.resume)
    try:
        return _run(s, ledger, progress, t_start)
    finally:
        ledger.close()


def _run(s: CampaignSettings, ledger: Ledger, progress: ProgressCallback, t_start: float) -> CampaignSummary:
    n_max = s.rule.max_rollouts
    cid, known = _open_campaign(s, ledger)
    _check_recorded_regimes(s, known)
    state = _OrderedEvidence(s.rule, s.fixed, known, s.regime_rule(), len(s.regimes.labels) if s.regimes else 0)
    tally = _Tally(known=len(known))
    if s.on_error == "abort":
        tally.aborted = next((r for r in known.values() if r.errored), None)
    if progress:
        progress(state.progress(len(known)))
    horizon = n_max if s.stop_after is None else min(n_max, int(s.stop_after))
    todo = [i for i in range(horizon) if i not in known]
    if s.allocates and not state.done and tally.aborted is None:
        _collect_in_blocks(s, ledger, cid, horizon, state, tally, progress)
    elif not state.done and tally.aborted is None and todo:
        _collect(s, ledger, cid, todo, state, tally, progress)
    if tally.aborted is not None:
        ledger.set_status(cid, "aborted")
        raise RuntimeFailure(
            f"expected no rollout errors with --on-error abort, got rollout {tally.aborted.index}: "
            f"{tally.aborted.error}; no decision was made")
    paused = not state.done and state.n >= horizon
    if not state.done and not paused:
        ledger.set_status(cid, "failed")
        raise RuntimeFailure(expected(f"results for rollouts 0…{horizon - 1}", f"{state.n} in order"))

    results = [state.by_index[i] for i in sorted(state.by_index)]
    result = replace(summarize(s, state, results, ledger_rows=ledger.count(cid)), campaign_id=cid,
                     ledger=None if ledger_path_is_memory(ledger) else str(ledger.path), steps=tally.steps,
                     rollouts_computed_now=tally.new_rows, wall_seconds=time.perf_counter() - t_start, paused=paused)
    status = "paused" if paused else "decided" if result.decision != "continue" else "undecided"
    summary = result.to_json()
    del summary["trajectory"]  # the ledger keeps the outcomes; q_n per n is recomputed from them
    ledger.set_status(cid, status, decision=result.decision, stopping_time=result.stopping_time, summary=summary)
    ledger.check_still_in_place()  # committed where the user will look for it, or no verdict
    return CampaignSummary(result, results)


@dataclass
class _Tally:
    """What this run of a campaign computed: rows before it, new rows, steps, the first error
    (with ``--on-error abort``) and the run of leading rollouts whose controller failed."""

    known: int
    new_rows: int = 0
    steps: int = 0
    failing: int = 0
    aborted: RolloutResult | None = None


def _open_campaign(s: CampaignSettings, ledger: Ledger) -> tuple[int, dict[int, RolloutResult]]:
    """The campaign to add to (resumed: its identity, on-error and seeds checked) and its rows."""
    if not s.resume:
        return _create(s, ledger), {}
    _check_resumable_identity(s.controller)
    try:
        campaign = find_resumable(ledger, identity_of(s), s.campaign_id, accept_unkeyed=s.accept_unkeyed)
    except LedgerError:
        extended = _extended(s, ledger)
        if extended is None:
            raise
        return extended
    match_forward(s.controller, campaign.controller)  # a campaign's evidence stays in one arithmetic
    if campaign.on_error != s.on_error:
        raise LedgerError(expected(f"--on-error {campaign.on_error} as campaign {campaign.id} was run with",
                                   s.on_error))
    known = {r.index: r for r in ledger.rollouts(campaign.id)}
    check_seeds(f"{ledger.path}, campaign {campaign.id}", s.master_seed, known.values(), conditions=s.conditions)
    return campaign.id, known


def _check_recorded_regimes(s: CampaignSettings, known: dict[int, RolloutResult]) -> None:
    """A resumed campaign that stops on regimes: each row's recorded regime is the one its ζ or
    its seed tree gives (the stopping time is decided on them)."""
    if s.regimes is None or s.allocates:  # allocated rows: checked block by block (_collect_in_blocks)
        return
    for r in known.values():
        if r.extra.get(REGIME_KEY) != s.regimes.index_of(r):
            raise LedgerError(expected(f"rollout {r.index}'s recorded regime to be the one its conditions give "
                                       f"({s.regimes.labels[s.regimes.index_of(r)]})", r.extra.get(REGIME_KEY)))


def _create(s: CampaignSettings, ledger: Ledger) -> int:
    return ledger.create_campaign(
        domain=str(s.domain_ref), controller=s.controller.describe(), spec=s.spec.describe(),
        conditions=s.conditions.describe(), rule=s.rule_json(), mode=s.mode, master_seed=s.master_seed,
        on_error=s.on_error, versions=software_versions())


def _extended(s: CampaignSettings, ledger: Ledger) -> tuple[int, dict[int, RolloutResult]] | None:
    """``--resume`` with only a larger N_max: the same evidence, continued. A new campaign under the
    longer rule starts with the old campaign's rows (the same seeds: rollout i depends only on the
    master seed and i), and its decision is recomputed over them; the old campaign stays as it was.
    None when the rule differs in more than N_max (the caller's refusal stands)."""
    try:
        stored = ledger.campaign(s.campaign_id).decision_rule()
    except LedgerError:  # no such campaign, or a search: the caller's refusal says so
        return None
    extended_rule = getattr(stored, "with_max_rollouts", None)
    if stored.max_rollouts >= s.rule.max_rollouts or extended_rule is None or extended_rule(s.rule.max_rollouts) != s.rule:
        return None
    shorter = {**identity_of(s), "rule_json": s.rule_json(stored)}
    campaign = find_resumable(ledger, shorter, s.campaign_id, accept_unkeyed=s.accept_unkeyed)
    if campaign.on_error != s.on_error:
        return None
    known = {r.index: r for r in ledger.rollouts(campaign.id)}
    check_seeds(f"{ledger.path}, campaign {campaign.id}", s.master_seed, known.values(), conditions=s.conditions)
    cid = _create(s, ledger)
    ledger.add_rollouts(cid, [known[i] for i in sorted(known)])
    return cid, known


def _collect_in_blocks(s: CampaignSettings, ledger: Ledger, cid: int, horizon: int, state: _OrderedEvidence,
                       tally: _Tally, progress: ProgressCallback) -> None:
    """Allocate the rows block by block to the least settled regimes (``block_after``: from the
    rows before the block) and run each block once the rows it depends on are in."""
    rule, count = s.regime_rule(), len(s.regimes.labels) if s.regimes is not None else 0
    if rule is None:
        return
    while not state.done and state.n < horizon:
        n = state.n  # rows 0 … n − 1 are in; the block holding row n starts at or before n
        start = block_start(rule, n)
        prefix = [state.by_index[i] for i in range(start)]
        block = block_after(rule, count, [r.extra[REGIME_KEY] for r in prefix], [int(r.safe) for r in prefix])
        components = {start + j: k for j, k in enumerate(block)}
        for i in components:
            known = state.by_index.get(i)
            if known is not None and known.extra.get(REGIME_KEY) != components[i]:
                raise LedgerError(expected(f"rollout {i}'s recorded regime to be the one its block was allocated "
                                           f"({s.regimes.labels[components[i]] if s.regimes else components[i]})",
                                           known.extra.get(REGIME_KEY)))
        todo = [i for i in components if i < horizon and i not in state.by_index]
        if not todo:
            break  # the block is in and decided nothing more (a ledger's rows past its horizon)
        _collect(s, ledger, cid, todo, state, tally, progress, components)
        if state.n < min(horizon, start + len(block)) and not state.done:
            break  # a block that did not complete (stopped, aborted): the caller says why


def _collect(s: CampaignSettings, ledger: Ledger, cid: int, todo: list[int], state: _OrderedEvidence,
             tally: _Tally, progress: ProgressCallback, components: dict[int, int] | None = None) -> None:
    """Run the rollouts ``todo`` on the backend, committing each as it arrives, until the rule
    stops; every way the run can end without a decision leaves the campaign's status saying so.
    ``components``: the regime each row was allocated (its ζ drawn from that component)."""
    task = RolloutTask(domain=s.domain, controller=s.controller.controller,
                       conditions=s.conditions if components is None else s.task_conditions(),
                       spec=s.spec, master_seed=s.master_seed, batch_size=s.chosen_batch_size(),
                       components=components)
    backend = s.backend or LocalBackend(s.workers, stall_timeout=s.stall_timeout)
    stop = False
    try:
        run = backend.run(task, todo, lambda: stop, state.frontier) if isinstance(backend, LocalBackend) else \
            backend.run(task, todo, lambda: stop)
        for result in checked_results(run, todo, task.env_seed_of):
            if s.regimes is not None:  # in the chain with the row: what the stopping time is decided on
                regime = components[result.index] if components is not None else s.regimes.index_of(result)
                result.extra = {**(result.extra or {}), REGIME_KEY: regime}
            _admit(s, ledger, cid, result, tally, len(todo))
            if s.on_error == "abort" and result.errored:
                tally.aborted = tally.aborted or result
                stop = True
            state.add(result)
            stop = stop or state.done
            if progress:
                progress(state.progress(tally.known + tally.new_rows))
    except KeyboardInterrupt:
        ledger.set_status(cid, "interrupted")
        raise
    except sqlite3.OperationalError as exc:
        if "full" not in str(exc):
            raise
        try:
            ledger.set_status(cid, "failed")
        except sqlite3.OperationalError:
            pass  # the status stays "running"; the rows written so far are intact
        raise RuntimeFailure(f"disk full at row {tally.known + tally.new_rows}: free space and run the same "
                             "command with --resume") from None
    except (RuntimeFailure, DomainError):
        ledger.set_status(cid, "failed")
        raise


def _admit(s: CampaignSettings, ledger: Ledger, cid: int, result: RolloutResult, tally: _Tally, todo: int) -> None:
    """Commit one rollout, after the checks that make the campaign itself invalid: a record
    without what the spec judges, a controller that failed on every call so far."""
    missing = sorted(s.spec.quantities - set(result.record)) if not result.errored else []
    if missing:
        # The domain's record lacks what the spec judges: the spec cannot apply.
        ledger.set_status(cid, "failed")
        raise ConfigError(expected(f"outcome records holding {missing[0]!r}, which the spec names",
                                   f"a {s.domain.name} record with {sorted(result.record)}"))
    ledger.add_rollout(cid, result)
    tally.new_rows += 1
    if tally.failing == tally.new_rows - 1 and _controller_failed(result):
        tally.failing += 1
    if tally.failing == tally.new_rows and tally.failing >= min(EVERY_CALL_FAILED, todo):
        ledger.set_status(cid, "failed")
        raise ControllerLoadError(expected("a controller that acts", f"the controller failed on every call of its "
                                           f"first {tally.failing} rollouts: {result.error}"))
    tally.steps += result.length


def ledger_path_is_memory(ledger: Ledger) -> bool:
    return str(ledger.path) == ":memory:"


class _OrderedEvidence:
    """Re-orders results by index and advances the decision over the contiguous prefix."""

    def __init__(self, rule: PosteriorRule, fixed: bool, known: dict[int, RolloutResult],
                 regime_rule: RegimeRule | None = None, regimes: int = 0) -> None:
        self.rule = rule
        self.fixed = fixed
        #: Stopping on regimes: the regime rule's walk over the prefix (the one an audit recomputes).
        self.regime_walk = None if regime_rule is None else RegimeWalk(regime_rule, regimes)
        self.by_index: dict[int, RolloutResult] = {}
        self.n = 0
        self.successes = 0
        self.decision = Decision.CONTINUE
        self.stopping_time: int | None = None
        self.done = False
        self._frontier: tuple[tuple[int, int], int] | None = None
        for r in sorted(known.values(), key=lambda r: r.index):
            self.add(r)

    def add(self, r: RolloutResult) -> None:
        self.by_index[r.index] = r
        while not self.done and self.n in self.by_index:
            row = self.by_index[self.n]
            self.successes += int(row.safe)
            self.n += 1
            if self.regime_walk is not None:
                d = self.regime_walk.add(row.extra[REGIME_KEY], row.safe)
                if d is not Decision.CONTINUE:
                    self.stopping_time, self.decision = self.n, d
                self.done = d is not Decision.CONTINUE or self.n == self.regime_walk.rule.max_rollouts
                continue
            d = self.rule.decide(self.successes, self.n)
            if stops(self.rule, d, self.n):
                if self.stopping_time is None:
                    self.stopping_time, self.decision = self.n, d
                if not self.fixed or self.n == self.rule.max_rollouts:
                    self.done = True

    def frontier(self, workers: int) -> int:
        """The first index not worth starting yet: the rollouts up to the earliest n at which the
        rule could stop (``stats.boundary.earliest_stop``), and one more per worker to keep each
        busy while the contiguous prefix fills (the look-ahead; evidence does not depend on it).
        A fixed campaign needs every rollout."""
        if self.fixed:
            return self.rule.max_rollouts
        if self.regime_walk is not None:  # the next look is the earliest the regime rule can stop
            return next_look(self.regime_walk.rule, self.n) + workers
        if self._frontier is None or self._frontier[0] != (self.successes, self.n):  # moves only with the prefix
            self._frontier = ((self.successes, self.n), earliest_stop(self.rule, self.successes, self.n))
        return self._frontier[1] + workers

    def progress(self, computed: int) -> Progress:
        q = self.rule.statistic(self.successes, self.n) if self.n else float("nan")
        decision = self.decision.value if self.stopping_time is not None else "continue"
        return Progress(self.n, self.successes, self.n - self.successes, q, decision, computed,
                        self.rule.max_rollouts)


def summarize(s: CampaignSettings, state: _OrderedEvidence, results: list[RolloutResult],
              ledger_rows: int) -> ValidationResult:
    """The campaign's verdict from its outcomes in index order (eq:sequential_decision_rule,
    eq:stopping_time), with what the rollouts showed beside it."""
    rule = s.rule
    decided: Any = (state.regime_walk.stop(state.decision) if state.regime_walk is not None else
                    campaign_decision(rule, [int(state.by_index[i].safe) for i in range(state.n)], fixed=s.fixed))
    n_used, successes = decided.trials, decided.successes
    used = [state.by_index[i] for i in range(n_used)]
    post = rule.prior.update(successes, n_used)
    seq = run_sequential(rule, [int(r.safe) for r in used])
    decision = decided.decision.value
    p_hat = successes / n_used if n_used else None
    return ValidationResult(
        decision=decision, inconclusive=decision == "continue" and n_used == rule.max_rollouts,
        stopping_time=decided.stopping_time, trials=n_used, successes=successes, failures=n_used - successes,
        empirical_success_rate=p_hat,
        empirical_decision="approve" if p_hat is not None and p_hat >= rule.p0 else "reject",
        approval_probability=post.approval_probability(rule.p0), false_approval_risk=post.false_approval_risk(rule.p0),
        posterior_alpha=post.alpha, posterior_beta=post.beta, posterior_mean=post.mean,
        credible_interval=post.credible_interval(0.95),
        constraint_pass_rates={c: (sum(r.flags.get(c, False) for r in used) / n_used if n_used else None)
                               for c in s.spec.names},
        end_reasons=dict(sorted(Counter(r.end_reason for r in used).items())),
        errored_rollouts=sum(r.errored for r in used),
        mean_reward=(sum(r.reward for r in used) / n_used) if n_used else None,
        rollouts_computed=ledger_rows, mode=s.mode, controller=s.controller.describe(), domain=s.domain.name,
        conditions=s.conditions.name, spec=s.spec.name, master_seed=s.master_seed, on_error=s.on_error,
        rule=rule.describe(), seeds=tuple(r.seed for r in used),
        trajectory=tuple(TrajectoryPoint(st.n, st.successes, st.statistic) for st in seq.trajectory),
        sequential_decision=seq.decision.value if s.fixed else None,
        sequential_stopping_time=seq.stopping_time if s.fixed else None,
        stopped_on_regimes=None if s.regimes is None else s.regimes.describe(),
        regime_allocation=None if s.regimes is None else s.regime_allocation,
    )
