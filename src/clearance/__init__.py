"""clearance: Bayesian deployment approval of learned controllers from finite rollouts.

Importing the package is cheap: the statistics core needs only numpy and scipy, and
nothing here imports gymnasium or torch until it is used. The public API::

    clearance.validate(controller, conditions="paper", ...) -> clearance.Verdict
    clearance.select(candidates, alpha=0.05, ...)           -> clearance.SelectionResult (family-wise)
    clearance.audit_ledger(ledger, sample=None)             -> clearance.AuditResult (rows re-simulated, bitwise)
    clearance.falsify(controller, budget=1000) / estimate(controller, target_rse=0.2) /
    sensitivity(controller)                                 -> where, how often, why it fails
    clearance.posterior(successes, trials, prior=(1, 1))   -> clearance.Posterior
    clearance.approval_probability(successes, trials, p0)
    clearance.run_sequential(rule, outcomes)                 -> decision, stopping time, q_n
    clearance.operating_characteristics(rule, p)            (exact; monte_carlo_… to check it)
    clearance.design_rule(clearance.DesignRequirements(...))
    clearance.optimal_test(p0, alpha, p1, power, max_rollouts)  -> the optimal boundary test
    clearance.separation(p0, alpha, power, rollouts)        -> the smallest p1 a budget separates
    clearance.BayesianRule and the comparators (EmpiricalRule, ClopperPearsonRule, SPRTRule,
    SuccessRunRule), clearance.BoundaryRule, clearance.BetaPrior, clearance.Decision
    clearance.bayes_risk_rule(clearance.Costs(c, L_A, L_R), max_rollouts) -> the least expected loss
    clearance.regime_posterior(successes, trials, p0)       -> every regime fit? (hierarchical, exact grid)
    clearance.sim_to_real(S_sim, n_sim, S_real, n_real, p0) -> q on the real system (power prior)
    clearance.design_cusum(p0, degraded, arl)               -> the monitor's design, exact run lengths
    clearance.attest(ledger_ref, out) / clearance.verify(attestation, public_key) -> signed verdicts

Errors are :class:`ClearanceError` subclasses; each maps to one CLI exit code.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

from clearance.errors import (
    ClearanceError,
    ConfigError,
    ControllerLoadError,
    InvalidInputError,
    LedgerError,
    RuntimeFailure,
)

#: name → module of the names exported lazily (importing them loads their layer only then).
_LAZY = {
    "validate": "clearance.api", "Verdict": "clearance.api",
    "falsify": "clearance.api", "estimate": "clearance.api", "sensitivity": "clearance.api",
    "select": "clearance.api", "audit_ledger": "clearance.audit", "AuditResult": "clearance.audit",
    "ValidationResult": "clearance.campaign.result",
    "SelectionResult": "clearance.runs.selection",
    "posterior": "clearance.stats.posterior", "approval_probability": "clearance.stats.posterior",
    "false_approval_risk": "clearance.stats.posterior", "BetaPrior": "clearance.stats.posterior",
    "Posterior": "clearance.stats.posterior",
    "BayesianRule": "clearance.stats.rules", "Decision": "clearance.stats.rules",
    "DecisionRule": "clearance.stats.rules", "EmpiricalRule": "clearance.stats.rules",
    "ClopperPearsonRule": "clearance.stats.rules", "SuccessRunRule": "clearance.stats.rules",
    "SPRTRule": "clearance.stats.rules", "BoundaryRule": "clearance.stats.rules",
    "run_sequential": "clearance.stats.sequential", "approval_boundary": "clearance.stats.boundary",
    "operating_characteristics": "clearance.stats.operating", "false_approval_rate": "clearance.stats.operating",
    "monte_carlo_operating_characteristics": "clearance.stats.operating",
    "design_rule": "clearance.stats.design", "DesignRequirements": "clearance.stats.design",
    "calibrate_tau_accept": "clearance.stats.design",
    "optimal_test": "clearance.stats.optimal", "separation": "clearance.stats.separation",
    "predictive_probability": "clearance.stats.predictive", "probability_best": "clearance.stats.ranking",
    "plan_campaign": "clearance.stats.planning", "smallest_max_rollouts": "clearance.stats.planning",
    "bayes_risk_rule": "clearance.stats.bayes_risk", "Costs": "clearance.stats.bayes_risk",
    "regime_posterior": "clearance.stats.hierarchical", "sim_to_real": "clearance.stats.sim_to_real",
    "design_cusum": "clearance.stats.monitoring", "attest": "clearance.runs.attest", "verify": "clearance.runs.attest",
}

__all__ = ["ClearanceError", "ConfigError", "ControllerLoadError", "InvalidInputError", "LedgerError",
           "RuntimeFailure", "__version__", *sorted(_LAZY)]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'clearance' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
