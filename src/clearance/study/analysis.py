"""The study's analyses as rows: what each table and figure of a study shows, computed from
its evidence. ``clearance.report.study`` only renders these rows (tables, figures, README).

Every function here is pure: evidence in, plain rows (dicts of numbers and short strings) out.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from clearance.conditions import ConditionDistribution
from clearance.domains import load_conditions
from clearance.domains.base import Domain
from clearance.stats import (
    ClopperPearsonRule,
    DecisionRule,
    EmpiricalRule,
    PosteriorRule,
    SPRTRule,
    SuccessRunRule,
    false_approval_rate,
    operating_characteristics,
)
from clearance.stats.conditional import binned_capability
from clearance.stats.ranking import probability_best
from clearance.stats.reweighting import importance_reweight
from clearance.study.protocol import ControllerEvidence

#: The paper's reported outcomes (tab:sequential_validation_outcomes, tab:training_progression_summary):
#: stopping rollout, decision, success rate, q_N.
PAPER = {
    "PPO-1M": (30, "reject", 0.413, 0.0000), "PPO-2M": (32, "reject", 0.898, 0.0123),
    "PPO-3M": (30, "reject", 0.821, 0.0000), "PPO-4M": (30, "reject", 0.789, 0.0000),
    "PPO-5M": (30, "reject", 0.794, 0.0000), "PPO-6M": (31, "reject", 0.886, 0.0046),
    "PPO-7M": (100, "continue", 0.941, 0.2415), "PPO-8M": (30, "reject", 0.872, 0.0005),
    "PPO-9M": (31, "reject", 0.889, 0.0046), "PPO-10M": (100, "continue", 0.957, 0.5729),
    "SAC-1M": (30, "reject", 0.880, 0.0016), "SAC-2M": (74, "approve", 0.990, 0.9645),
}
#: The paper's fixed campaign: N = 100 rollouts judged against p0 = 0.95 (its q_N column).
PAPER_ROLLOUTS, PAPER_P0 = 100, 0.95
#: The operating-condition parameters the conditional-capability analysis bins.
SHIFT_PARAMETERS = ("wind_power", "turbulence_power", "main_engine_gain", "gravity")
#: Capabilities at which the operating-characteristics tables report P(approve) and E[N].
OC_POINTS = (0.90, 0.93, 0.95, 0.97, 0.99)
#: The capability grid of the operating-characteristics curves.
OC_GRID = np.linspace(0.85, 1.0, 151)


def outcome_rows(evidence: Sequence[ControllerEvidence], p0: float
                 ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Per checkpoint: the sequential outcome beside the paper's, and the fixed-N empirical and
    Bayesian decisions judged against the reference capability ("right", "wrong", "undecided")."""
    seq_rows, summary_rows = [], []
    for ev in evidence:
        name = ev.entry.name
        paper = PAPER.get(name)
        seq_rows.append({"controller": name, "stopping rollout": ev.sequential["stopping_time"],
                         "decision": ev.sequential["decision"],
                         "paper stopping rollout": paper[0] if paper else None,
                         "paper decision": paper[1] if paper else None})
        ref, fx = ev.reference, ev.fixed
        lo, hi = ref["credible_interval"]
        truth = ref["posterior_mean"] >= p0
        right = _judge(truth, settled=not (lo < p0 < hi))
        summary_rows.append({
            "controller": name, "success": fx["empirical_success_rate"], "empirical": fx["empirical_decision"],
            "q_N": fx["approval_probability"], "bayesian": fx["decision"],
            "reference p (mean)": ref["posterior_mean"], "reference 95% CI": f"[{lo:.3f}, {hi:.3f}]",
            "reference P(p≥p0)": ref["approval_probability"], "p ≥ p0?": bool(truth),
            "empirical right?": right(fx["empirical_decision"]), "bayesian right?": right(fx["decision"]),
            "sequential right?": right(ev.sequential["decision"]),
        })
    return seq_rows, summary_rows


def _judge(truth: bool, settled: bool) -> Callable[[str], str]:
    def right(decision: str) -> str:
        if decision == "continue":
            return "undecided"
        ok = (decision == "approve") == truth
        return ("right" if ok else "wrong") + ("" if settled else " (reference uncertain)")
    return right


def comparator_rules(rule: PosteriorRule) -> dict[str, DecisionRule]:
    """The paper's rule and the frequentist comparators at the same p0 and N_max."""
    n = rule.max_rollouts
    return {
        "Bayesian (sequential)": rule,
        f"empirical at {n}": EmpiricalRule(rule.p0, n),
        f"Clopper–Pearson 95 % at {n}": ClopperPearsonRule(rule.p0, 0.95, n),
        "success run (C = 0.95)": SuccessRunRule(rule.p0, 0.95),
        "SPRT (p1 = 0.99, α 0.05, β 0.1)": SPRTRule(rule.p0, 0.99, 0.05, 0.10, max_rollouts=n),
    }


def operating_rows(rules: dict[str, DecisionRule], rate_label: str = "false-approval rate",
                   grid: np.ndarray = OC_GRID) -> tuple[list[dict[str, Any]], dict[str, np.ndarray]]:
    """Exact operating characteristics per rule: a row (sup false approval, P(approve|p) and
    E[N|p] at ``OC_POINTS``) and the P(approve | p) curve over ``grid``."""
    rows, curves = [], {}
    for label, r in rules.items():
        curves[label] = operating_characteristics(r, grid).approve
        at = operating_characteristics(r, list(OC_POINTS))
        row: dict[str, Any] = {"rule": label, rate_label: false_approval_rate(r)}
        for p, a, n in zip(at.p, at.approve, at.expected_rollouts):
            row[f"P(approve|{p:g})"] = float(a)
            row[f"E[N]|{p:g}"] = float(n)
        rows.append(row)
    return rows, curves


def designed_rule_comparison(evidence: Sequence[ControllerEvidence], rule: PosteriorRule
                             ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[str, np.ndarray]]:
    """The paper's rule, ``clearance design``'s Bayesian rule and the optimal boundary table for
    the same p0 and prior (α 0.05, power 0.8 at 0.99; the table on the designed rule's N_max):
    decisions on the same outcome streams, exact OC rows, curves."""
    from clearance.stats import DesignRequirements, design_rule, optimal_test, run_sequential

    designed = design_rule(DesignRequirements(p0=rule.p0, prior=rule.prior)).design.rule
    optimal = optimal_test(p0=rule.p0, max_rollouts=designed.max_rollouts, prior=rule.prior).rule
    rules = {"paper": rule, "designed": designed, "optimal": optimal}
    rows = []
    for ev in evidence:
        outcomes = [int(r.safe) for r in ev.reference_results]
        row: dict[str, Any] = {"controller": ev.entry.name}
        for name, r in rules.items():
            result = run_sequential(r, outcomes[:r.max_rollouts])
            row[f"{name} rule"], row[f"{name} N_π"] = result.decision.value, result.stopping_time
        rows.append(row)
    label = (f"designed: τ_A {designed.tau_accept:.4g}, τ_R {designed.tau_reject:g}, "
             f"N {designed.min_rollouts}–{designed.max_rollouts}")
    oc_rows, curves = operating_rows({"paper's rule": rule, label: designed,
                                      f"optimal: boundary table, N_max {optimal.max_rollouts}": optimal})
    return rows, oc_rows, curves


def zoo_comparison_rows(evidence: Sequence[ControllerEvidence]) -> list[dict[str, Any]]:
    """One row per checkpoint of every run, for the zoo-against-zoo table."""
    rows = []
    for ev in evidence:
        if ev.entry.algo == "baseline":
            continue
        lo, hi = ev.reference["credible_interval"]
        rows.append({"run": ev.entry.run, "checkpoint": ev.entry.name, "timesteps": ev.entry.timesteps,
                     "mean reward": ev.fixed["mean_reward"], "capability (reference mean)": ev.reference["posterior_mean"],
                     "reference 95% CI": f"[{lo:.3f}, {hi:.3f}]", "sequential": ev.sequential["decision"],
                     "stopping time": ev.sequential["stopping_time"]})
    return rows


def capability_by_run(evidence: Sequence[ControllerEvidence]) -> dict[str, list[tuple[int, float]]]:
    """Per training run, (timesteps, reference capability) of its checkpoints."""
    runs: dict[str, list[tuple[int, float]]] = {}
    for ev in evidence:
        if ev.entry.algo != "baseline":
            runs.setdefault(ev.entry.run, []).append((ev.entry.timesteps, ev.reference["posterior_mean"]))
    return runs


def attribution_rows(evidence: Sequence[ControllerEvidence]) -> list[dict[str, Any]]:
    """Per checkpoint, each constraint's pass rate, the joint safe rate and the product of the
    marginals (they differ when constraints are dependent)."""
    rows = []
    for ev in evidence:
        rates = ev.reference["constraint_pass_rates"]
        rows.append({"controller": ev.entry.name, **rates,
                     "joint safe rate": ev.reference["empirical_success_rate"],
                     "product of marginals": float(np.prod(list(rates.values())))})
    return rows


def conditional_capability(best: ControllerEvidence, p0: float
                           ) -> tuple[dict[str, list[dict[str, Any]]], list[dict[str, Any]]]:
    """Binned conditional capability p(ζ) of one checkpoint per ``SHIFT_PARAMETERS`` entry that
    varies in its reference campaign: the panels (rows per parameter) and the table rows."""
    res = best.reference_results
    y = np.array([r.safe for r in res])
    panels, rows = {}, []
    for param in SHIFT_PARAMETERS:
        vals = np.array([float(r.conditions.get(param, np.nan)) for r in res])
        if not np.all(np.isfinite(vals)) or vals.max() == vals.min():
            continue
        bins = binned_capability(vals, y, 5, p0)
        panels[param] = bins
        rows += [{"parameter": param, "bin": f"[{r['lo']:.3g}, {r['hi']:.3g}]", "n": r["n"], "S": r["successes"],
                  "posterior mean": r["mean"], "95% CI": f"[{r['ci_lo']:.3f}, {r['ci_hi']:.3f}]",
                  "P(p≥p0)": r["approval_probability"]} for r in bins]
    return panels, rows


def shift_rows(strongest: Sequence[ControllerEvidence]) -> list[dict[str, Any]]:
    """The strongest checkpoints under each condition preset."""
    rows = []
    for ev in strongest:
        for preset, d in ev.shift.items():
            p = d["payload"]
            lo, hi = p["credible_interval"]
            rows.append({"controller": ev.entry.name, "conditions": preset, "n": p["trials"], "S": p["successes"],
                         "posterior mean": p["posterior_mean"], "95% CI": f"[{lo:.3f}, {hi:.3f}]",
                         "P(p≥p0)": p["approval_probability"], "decision at N": p["decision"]})
    return rows


def reweighting_rows(best: ControllerEvidence, conditions: ConditionDistribution, domain: Domain
                     ) -> list[dict[str, Any]]:
    """Importance re-weighting of ``best``'s reference rollouts to other condition
    distributions, beside the direct estimate where the study ran one."""
    from clearance.conditions import ConditionDistribution, Uniform

    res = best.reference_results
    y = np.array([r.safe for r in res], dtype=float)
    cols = {k: np.array([float(r.conditions[k]) for r in res]) for k in conditions.marginals}
    source = conditions.log_density(cols)
    high_wind = ConditionDistribution("paper, wind_power U(4, 8)", {**conditions.marginals, "wind_power": Uniform(4.0, 8.0)})
    strong_turb = ConditionDistribution("paper, turbulence U(0.4, 0.8)",
                                        {**conditions.marginals, "turbulence_power": Uniform(0.4, 0.8)})
    rows = []
    for target in (high_wind, strong_turb, load_conditions(domain, "stress")):
        try:
            lt = target.log_density(cols)
        except Exception as exc:  # a target naming other parameters
            rows.append({"target": target.name, "estimate": None, "ESS": 0.0, "n": len(res), "warning": str(exc)})
            continue
        est = importance_reweight(y, source, lt, uncovered=uncovered_parameters(conditions, target))
        direct = None
        if target.name == "stress" and "stress" in best.shift:
            direct = best.shift["stress"]["payload"]["empirical_success_rate"]
        rows.append({"target": target.name, "estimate": est.estimate, "ESS": est.effective_sample_size, "n": est.n,
                     "zero-weight fraction": est.zero_weight_fraction, "direct estimate": direct,
                     "warning": est.warning or ""})
    return rows


def uncovered_parameters(source: ConditionDistribution, target: ConditionDistribution) -> tuple[str, ...]:
    """Parameters whose target support reaches outside the source's (importance weights cannot see there)."""
    out = []
    for k, m in target.marginals.items():
        src = source.marginals.get(k)
        if src is None:
            out.append(k)
            continue
        (lo_t, hi_t), (lo_s, hi_s) = m.support(), src.support()
        if lo_t < lo_s or hi_t > hi_s:
            out.append(k)
    return tuple(sorted(out))


def ranking_rows(evidence: Sequence[ControllerEvidence]) -> list[dict[str, Any]]:
    """Checkpoints ranked by P(best), then P(p ≥ p0), then the posterior mean (reference evidence)."""
    a = np.array([ev.reference["posterior_alpha"] for ev in evidence])
    b = np.array([ev.reference["posterior_beta"] for ev in evidence])
    rows = ({"controller": ev.entry.name, "reference S/n": f"{ev.reference['successes']}/{ev.reference['trials']}",
             "posterior mean": ev.reference["posterior_mean"],
             "P(p ≥ p0)": ev.reference["approval_probability"], "P(best)": float(pb)}
            for ev, pb in zip(evidence, probability_best(a, b)))
    # Ties in P(best) and P(p ≥ p0) (both ≈ 0 for weak checkpoints) fall back to the
    # posterior mean, so 88/1000 ranks above 30/1000.
    return sorted(rows, key=lambda r: (-r["P(best)"], -r["P(p ≥ p0)"], -r["posterior mean"]))


def strongest_by_run(evidence: Sequence[ControllerEvidence]) -> dict[str, str]:
    """Per training run, the checkpoint with the highest reference capability."""
    kept: dict[str, ControllerEvidence] = {}
    for ev in evidence:
        if ev.entry.algo == "baseline":
            continue
        best = kept.get(ev.entry.run)
        if best is None or ev.reference["posterior_mean"] > best.reference["posterior_mean"]:
            kept[ev.entry.run] = ev
    return {run: ev.entry.name for run, ev in kept.items()}


def paper_q_reproduction() -> tuple[list[str], list[str]]:
    """Which S out of ``PAPER_ROLLOUTS`` reproduces each non-zero q_N the paper prints (computed,
    not copied): the checkpoints whose Success column agrees with that S, and those whose does not."""
    from clearance.stats import approval_probability

    def q(k: int) -> float:  # q_N rounded as the paper prints it
        return round(approval_probability(k, PAPER_ROLLOUTS, PAPER_P0), 4)

    consistent, inconsistent = [], []
    for name, (_, _, success, q_paper) in PAPER.items():
        if q_paper <= 0:
            continue
        s = min(range(PAPER_ROLLOUTS + 1), key=lambda k: abs(q(k) - q_paper))
        if q(s) != q_paper:
            continue
        if round(success * PAPER_ROLLOUTS, 6) == s:
            consistent.append(f"{name} (S = {s})")
        else:
            inconsistent.append(f"{name}: q_N {q_paper:.4f} = q({s}, {PAPER_ROLLOUTS}) but Success {success:.1%}")
    return consistent, inconsistent


def boundary_facts(rule: PosteriorRule) -> dict[str, Any]:
    """The approval boundary at N_max: the least approving S with its q, the q one success
    short of it, and the least S the empirical rule approves."""
    from clearance.stats import approval_boundary

    n = rule.max_rollouts
    b = approval_boundary(rule, n)
    a = b.min_successes_to_approve
    return {"n": n, "min_successes": a,
            "q_at": b.statistic[a] if a is not None else None,
            "q_below": b.statistic[a - 1] if a else None,
            "empirical_min_successes": int(np.ceil(rule.p0 * n - 1e-9))}
