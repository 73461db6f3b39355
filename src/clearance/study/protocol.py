"""``clearance study``: the paper's experimental protocol over the zoo, and what it leaves out.

For every checkpoint: the sequential campaign (N_min 30, N_max 100), the fixed
100-rollout campaign, and a reference campaign of ≥ 1000 rollouts on another master
seed (the controller's reference capability). Every controller sees the same operating
conditions in the same order (one master seed for all: common random numbers), so their
evidence is comparable, as the paper asks ("the same deployment-condition distribution is
used consistently during validation for all controllers").

All evidence goes to one ledger, ``OUT/ledger.sqlite``. The study is incremental: a
campaign already in the ledger with the same identity is resumed (or reused when
finished), never recomputed; the tables and figures are regenerated from the ledger.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from clearance.domains import get_domain, load_conditions
from clearance.errors import InvalidInputError, expected
from clearance.evidence.ledger import Ledger
from clearance.evidence.records import RolloutResult
from clearance.policies import load_controller
from clearance.policies.base import LoadedController
from clearance.runs.zoo import ZooEntry, load_zoo
from clearance.stats import BayesianRule, PosteriorRule
from clearance.study.reuse import reuse_or_run

#: Offsets of the master seeds of the reference and shift campaigns from the study seed.
REFERENCE_SEED_OFFSET = 1_000_003
SHIFT_SEED_OFFSET = 2_000_003


@dataclass
class StudyConfig:
    zoo: Path
    out: Path
    conditions: str = "paper"
    reference_rollouts: int = 1000
    shift_rollouts: int = 1000
    workers: int | None = None
    quick: bool = False
    seed: int = 0
    rule: PosteriorRule = field(default_factory=BayesianRule)
    backend: Any = None  # None: the local backend
    #: Built-in controllers studied beside the zoo (the tuned heuristic sits near p0).
    baselines: tuple[str, ...] = ("tuned-heuristic",)
    #: The falsification section's budgets (0: no section): falsify, and estimate at most.
    falsify_budget: int = 1000
    estimate_budget: int = 4000
    #: Rows of the Saltelli design of the first baseline's Sobol' indices (0: none).
    sensitivity_samples: int = 256

    def __post_init__(self) -> None:
        self.zoo, self.out = Path(self.zoo), Path(self.out)
        for name in ("reference_rollouts", "shift_rollouts"):
            if getattr(self, name) < 1:
                raise InvalidInputError(expected(f"--{name.replace('_', '-')} ≥ 1", getattr(self, name)))
        if self.quick:
            self.reference_rollouts = min(self.reference_rollouts, 150)
            self.shift_rollouts = min(self.shift_rollouts, 100)
            self.falsify_budget = min(self.falsify_budget, 100)
            self.estimate_budget = min(self.estimate_budget, 400)
            self.sensitivity_samples = min(self.sensitivity_samples, 16)


@dataclass
class ControllerEvidence:
    entry: ZooEntry
    sequential: dict[str, Any]
    fixed: dict[str, Any]
    reference: dict[str, Any]
    fixed_results: list[RolloutResult]
    reference_results: list[RolloutResult]
    shift: dict[str, dict[str, Any]] = field(default_factory=dict)


def select_quick(entries: list[ZooEntry]) -> list[ZooEntry]:
    """A few checkpoints: the first and last of each algorithm."""
    out: list[ZooEntry] = []
    for run in dict.fromkeys(e.run for e in entries):
        group = [e for e in entries if e.run == run]
        for e in (group[0], group[-1]):
            if e not in out:
                out.append(e)
    return out


def reference_counts(ledger_path: Path, name: str, conditions: str = "paper") -> tuple[int, int] | None:
    """(S, n) of controller ``name``'s reference campaign in a study ledger (None: none there)."""
    if not ledger_path.is_file():
        return None
    with Ledger(ledger_path, create=False, readonly=True) as led:
        for c in led.campaigns():
            if (c.controller_name == name and c.master_seed == REFERENCE_SEED_OFFSET and c.mode == "fixed"
                    and c.conditions.get("name") == conditions and c.summary):
                return int(c.summary["successes"]), int(c.summary["trials"])
    return None


def run_study(cfg: StudyConfig, log: Callable[[str], None] = print) -> StudyResult:
    t0 = time.perf_counter()
    entries = load_zoo(cfg.zoo)
    if cfg.quick:
        entries = select_quick(entries)
    # Baselines are controllers too (path = the built-in's name), but never "the strongest
    # checkpoint": the shift and p(ζ) analyses are about the zoo.
    entries += [ZooEntry(name, Path(name), "baseline", 0) for name in cfg.baselines]
    domain = get_domain("lunar-lander")
    conditions = load_conditions(domain, cfg.conditions)
    spec = domain.default_spec()
    controllers: dict[str, LoadedController] = {}
    for e in entries:  # every entry must load before any work starts
        try:
            controllers[e.name] = load_controller(str(e.path), domain)
        except InvalidInputError as exc:
            raise InvalidInputError(f"zoo entry {e.name}: {exc}") from None
    cfg.out.mkdir(parents=True, exist_ok=True)
    ledger_path = cfg.out / "ledger.sqlite"
    rule = cfg.rule
    reference_rule = rule.with_max_rollouts(cfg.reference_rollouts)
    evidence: list[ControllerEvidence] = []
    for e in entries:
        base = dict(domain=domain, controller=controllers[e.name], conditions=conditions, spec=spec,
                    workers=cfg.workers, backend=cfg.backend)
        seq, _ = reuse_or_run(ledger_path, base, rule=rule, master_seed=cfg.seed)
        fixed, fixed_results = reuse_or_run(ledger_path, base, rule=rule, master_seed=cfg.seed, fixed=True)
        ref, ref_results = reuse_or_run(ledger_path, base, rule=reference_rule, fixed=True,
                                     master_seed=cfg.seed + REFERENCE_SEED_OFFSET)
        log(f"{e.name:8s} sequential {seq['decision']:8s} at {seq['stopping_time']:3d}; fixed S = {fixed['successes']}/{fixed['trials']} "
            f"q = {fixed['approval_probability']:.4f}; reference {ref['successes']}/{ref['trials']}")
        evidence.append(ControllerEvidence(e, seq, fixed, ref, fixed_results, ref_results))

    # Distribution shift: the strongest checkpoints under every preset.
    ranked = sorted((ev for ev in evidence if ev.entry.algo != "baseline"),
                    key=lambda ev: ev.reference["posterior_mean"], reverse=True)
    strongest = ranked[: 1 if cfg.quick else 2]
    shift_rule = rule.with_max_rollouts(cfg.shift_rollouts)
    for ev in strongest:
        for preset in ("nominal", "paper", "stress"):
            base = dict(domain=domain, controller=controllers[ev.entry.name],
                        conditions=load_conditions(domain, preset), spec=spec, workers=cfg.workers,
                        backend=cfg.backend)
            payload, results = reuse_or_run(ledger_path, base, rule=shift_rule, fixed=True,
                                         master_seed=cfg.seed + SHIFT_SEED_OFFSET)
            ev.shift[preset] = {"payload": payload, "results": results}
            log(f"{ev.entry.name:8s} under {preset:8s}: {payload['successes']}/{payload['trials']} safe")

    falsification: list[dict[str, Any]] = []
    if cfg.falsify_budget:
        from clearance.study.falsification import falsification_rows

        base = dict(domain=domain, conditions=conditions, spec=spec, workers=cfg.workers, backend=cfg.backend)
        falsification = falsification_rows(evidence, controllers, base, rule, ledger_path, cfg.seed,
                                           cfg.falsify_budget, cfg.estimate_budget, log)
    sobol: list[dict[str, Any]] = []
    baseline = next((ev for ev in evidence if ev.entry.algo == "baseline"), None)
    if cfg.sensitivity_samples and baseline is not None:
        from clearance.study.falsification import sensitivity_rows

        base = dict(domain=domain, conditions=conditions, spec=spec, workers=cfg.workers, backend=cfg.backend)
        sobol = sensitivity_rows(baseline, controllers[baseline.entry.name], base, ledger_path, cfg.seed,
                                 cfg.sensitivity_samples)
    return StudyResult(cfg, evidence, strongest, conditions, domain, ledger_path, time.perf_counter() - t0,
                       falsification, sobol)


@dataclass
class StudyResult:
    """The evidence of a study; ``clearance.report.study`` renders it."""

    config: StudyConfig
    evidence: list[ControllerEvidence]
    strongest: list[ControllerEvidence]
    conditions: Any
    domain: Any
    ledger_path: Path
    wall_seconds: float
    #: The falsification section's rows (``study.falsification``), empty when not run.
    falsification: list[dict[str, Any]] = field(default_factory=list)
    #: The first baseline's Sobol' indices (``study.falsification.sensitivity_rows``).
    sensitivity: list[dict[str, Any]] = field(default_factory=list)
