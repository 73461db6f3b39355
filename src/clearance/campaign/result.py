"""What a validation campaign found, typed: the decision and the evidence it used (the paper's
q_n and 1 − q_n, the posterior, N_π), what the rollouts showed beside it (per-constraint pass
rates, end reasons, the empirical rate that is *not* the decision), and what ran. The CLI prints
from this; ``to_json()`` is the object ``clearance validate --json`` prints and the ledger keeps
as the campaign's summary (without its trajectory)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class TrajectoryPoint:
    """q_n after the first n outcomes (eq:approval_probability)."""

    n: int
    successes: int
    approval_probability: float

    def to_json(self) -> dict[str, Any]:
        return {"n": self.n, "successes": self.successes, "approval_probability": self.approval_probability}


@dataclass(frozen=True)
class ValidationResult:
    """One campaign's verdict and evidence (see the module docstring)."""

    decision: str
    #: Undecided at the horizon: labelled so nobody reads "continue" as "not yet run".
    inconclusive: bool
    stopping_time: int | None
    trials: int
    successes: int
    failures: int
    #: p̂ = S / n and what the plug-in rule p̂ ≥ p0 would say: shown, never the decision.
    empirical_success_rate: float | None
    empirical_decision: str
    approval_probability: float
    false_approval_risk: float
    posterior_alpha: float
    posterior_beta: float
    posterior_mean: float
    credible_interval: tuple[float, float]
    constraint_pass_rates: dict[str, float | None]
    end_reasons: dict[str, int]
    errored_rollouts: int
    mean_reward: float | None
    rollouts_computed: int
    mode: str
    controller: dict[str, str]
    domain: str
    conditions: str
    spec: str
    master_seed: int
    on_error: str
    rule: dict[str, Any]
    seeds: tuple[int, ...] = field(repr=False)
    trajectory: tuple[TrajectoryPoint, ...] = field(repr=False)
    #: A fixed-N campaign: what the sequential rule would have decided on the same outcomes.
    sequential_decision: str | None = None
    sequential_stopping_time: int | None = None
    #: Where and how it ran (set once the campaign is committed).
    campaign_id: int | None = None
    ledger: str | None = None
    steps: int = 0
    rollouts_computed_now: int = 0
    wall_seconds: float = 0.0
    paused: bool = False
    #: ``--calibrate-alpha``: the calibrated τ_A and the false-approval rates it was chosen by.
    calibration: dict[str, Any] | None = None
    #: A sequential campaign that stopped on regimes: the split it stopped on (``wind_power:4,8``,
    #: ``scenarios``); its decision and stopping time are the regime rule's.
    stopped_on_regimes: str | None = None
    #: How its rows got their regimes: ``G`` (drawn with ζ) or ``least-settled`` (allocated: the
    #: pooled q is then not P(p ≥ p0) under G, since the rows are not G's draws).
    regime_allocation: str | None = None

    @property
    def p0(self) -> float:
        return float(self.rule["p0"])

    def to_json(self) -> dict[str, Any]:
        """The JSON object of this result, keys in the order ``clearance validate --json`` has
        always printed them; optional parts only when present."""
        out: dict[str, Any] = {
            "decision": self.decision, "inconclusive": self.inconclusive, "stopping_time": self.stopping_time,
            "trials": self.trials, "successes": self.successes, "failures": self.failures,
            "empirical_success_rate": self.empirical_success_rate, "empirical_decision": self.empirical_decision,
            "approval_probability": self.approval_probability, "false_approval_risk": self.false_approval_risk,
            "posterior_alpha": self.posterior_alpha, "posterior_beta": self.posterior_beta,
            "posterior_mean": self.posterior_mean, "credible_interval": list(self.credible_interval),
            "constraint_pass_rates": dict(self.constraint_pass_rates), "end_reasons": dict(self.end_reasons),
            "errored_rollouts": self.errored_rollouts, "mean_reward": self.mean_reward,
            "rollouts_computed": self.rollouts_computed, "mode": self.mode, "controller": dict(self.controller),
            "domain": self.domain, "conditions": self.conditions, "spec": self.spec, "master_seed": self.master_seed,
            "on_error": self.on_error, "rule": dict(self.rule), "seeds": list(self.seeds),
            "trajectory": [t.to_json() for t in self.trajectory],
        }
        if self.sequential_decision is not None:
            out["sequential_decision"] = self.sequential_decision
            out["sequential_stopping_time"] = self.sequential_stopping_time
        if self.campaign_id is not None:
            out.update(campaign_id=self.campaign_id, ledger=self.ledger, steps=self.steps,
                       rollouts_computed_now=self.rollouts_computed_now, wall_seconds=self.wall_seconds,
                       paused=self.paused)
        if self.calibration is not None:
            out["calibration"] = dict(self.calibration)
        if self.stopped_on_regimes is not None:
            out["stopped_on_regimes"] = self.stopped_on_regimes
            out["regime_allocation"] = self.regime_allocation
        return out

    @staticmethod
    def from_json(data: Mapping[str, Any]) -> ValidationResult:
        """The result a ``to_json()`` object holds (a ledger's summary has no trajectory: empty)."""
        known = {k: v for k, v in data.items() if k in _FIELDS}
        known["credible_interval"] = tuple(data["credible_interval"])
        known["seeds"] = tuple(data.get("seeds", ()))
        known["trajectory"] = tuple(TrajectoryPoint(int(t["n"]), int(t["successes"]), float(t["approval_probability"]))
                                    for t in data.get("trajectory", ()))
        return ValidationResult(**known)


_FIELDS = frozenset(ValidationResult.__dataclass_fields__)
