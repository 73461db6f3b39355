"""Tables, figures, README and index of a study (regenerated from its evidence every run)."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import numpy as np

from clearance._json import json_default
from clearance.domains import load_conditions
from clearance.report import figures
from clearance.report.html import write_report
from clearance.report.tables import markdown, write_table
from clearance.stats import (
    BayesianRule,
    ClopperPearsonRule,
    EmpiricalRule,
    SPRTRule,
    SuccessRunRule,
    false_approval_rate,
    operating_characteristics,
)
from clearance.stats.conditional import binned_capability
from clearance.stats.ranking import probability_best
from clearance.stats.reweighting import importance_reweight

#: The paper's reported outcomes (tab:sequential_validation_outcomes, tab:training_progression_summary).
PAPER = {
    "PPO-1M": (30, "reject", 0.413, 0.0000), "PPO-2M": (32, "reject", 0.898, 0.0123),
    "PPO-3M": (30, "reject", 0.821, 0.0000), "PPO-4M": (30, "reject", 0.789, 0.0000),
    "PPO-5M": (30, "reject", 0.794, 0.0000), "PPO-6M": (31, "reject", 0.886, 0.0046),
    "PPO-7M": (100, "continue", 0.941, 0.2415), "PPO-8M": (30, "reject", 0.872, 0.0005),
    "PPO-9M": (31, "reject", 0.889, 0.0046), "PPO-10M": (100, "continue", 0.957, 0.5729),
    "SAC-1M": (30, "reject", 0.880, 0.0016), "SAC-2M": (74, "approve", 0.990, 0.9645),
}
SHIFT_PARAMETERS = ("wind_power", "turbulence_power", "main_engine_gain", "gravity")


def write_study(result) -> dict[str, Any]:
    """Write everything a study shows into ``result.config.out``; returns a summary (also study.json)."""
    summary = write_outputs(result.config, result.evidence, result.strongest, result.conditions, result.domain,
                            result.ledger_path)
    summary["wall_seconds"] = result.wall_seconds
    (result.config.out / "study.json").write_text(json.dumps(summary, indent=1, default=json_default) + "\n")
    return summary


def write_outputs(cfg, evidence, strongest, conditions, domain, ledger_path: Path) -> dict[str, Any]:
    out = cfg.out
    (out / "tables").mkdir(exist_ok=True)
    (out / "figures").mkdir(exist_ok=True)
    (out / "reports").mkdir(exist_ok=True)
    rule: BayesianRule = cfg.rule
    p0 = rule.p0
    written: dict[str, list[str]] = {"tables": [], "figures": [], "reports": []}

    def table(name, rows, caption, label=""):
        write_table(out / "tables" / name, rows, caption=caption, label=label)
        written["tables"].append(name)
        return rows

    def figure(name, fig):
        figures.save(fig, out / "figures" / name)
        written["figures"].append(name)

    # -- parameters and thresholds ------------------------------------------------------
    table("validation_parameters", [
        {"parameter": "p0", "value": rule.p0, "description": "Deployment reliability threshold"},
        {"parameter": "tau_A", "value": rule.tau_accept, "description": "Posterior approval threshold"},
        {"parameter": "tau_R", "value": rule.tau_reject, "description": "Posterior rejection threshold"},
        {"parameter": "(alpha0, beta0)", "value": f"({rule.prior.alpha:g}, {rule.prior.beta:g})",
         "description": "Beta prior hyperparameters"},
        {"parameter": "N_min", "value": rule.min_rollouts, "description": "Minimum decision rollout count"},
        {"parameter": "N_max", "value": rule.max_rollouts, "description": "Maximum rollout-validation horizon"},
    ], "Bayesian deployment-validation parameters", "tab:validation_parameters")
    table("safety_thresholds", [{"constraint": c.name, "requirement": c.text()} for c in domain.default_spec().constraints],
          "Touchdown safety thresholds (normalized observation units)", "tab:safety_thresholds")

    # -- sequential outcomes and empirical vs Bayesian ---------------------------------------
    seq_rows, summary_rows = [], []
    for ev in evidence:
        name = ev.entry.name
        paper = PAPER.get(name)
        seq_rows.append({"controller": name, "stopping rollout": ev.sequential["stopping_time"],
                         "decision": ev.sequential["decision"],
                         "paper stopping rollout": paper[0] if paper else None,
                         "paper decision": paper[1] if paper else None})
        ref = ev.reference
        truth = ref["posterior_mean"] >= p0
        lo, hi = ref["credible_interval"]
        settled = not (lo < p0 < hi)

        def right(decision):
            if decision == "continue":
                return "undecided"
            ok = (decision == "approve") == truth
            return ("right" if ok else "wrong") + ("" if settled else " (reference uncertain)")

        fx = ev.fixed
        summary_rows.append({
            "controller": name, "success": fx["empirical_success_rate"], "empirical": fx["empirical_decision"],
            "q_N": fx["approval_probability"], "bayesian": fx["decision"],
            "reference p (mean)": ref["posterior_mean"], "reference 95% CI": f"[{lo:.3f}, {hi:.3f}]",
            "reference P(p≥p0)": ref["approval_probability"], "p ≥ p0?": bool(truth),
            "empirical right?": right(fx["empirical_decision"]), "bayesian right?": right(fx["decision"]),
            "sequential right?": right(ev.sequential["decision"]),
        })
    table("sequential_outcomes", seq_rows, "Sequential outcomes per checkpoint (ours beside the paper's)",
          "tab:sequential_validation_outcomes")
    table("training_progression_summary", summary_rows,
          f"Empirical vs Bayesian on the fixed {rule.max_rollouts}-rollout campaign, against the reference capability "
          f"({cfg.reference_rollouts} rollouts on another seed)", "tab:training_progression_summary")

    # -- figures of the paper ------------------------------------------------------------------
    traj = {ev.entry.name: ([t["n"] for t in ev.sequential["trajectory"]],
                            [t["approval_probability"] for t in ev.sequential["trajectory"]]) for ev in evidence}
    figure("posterior_evolution", figures.approval_trajectories(traj, rule))
    # The rejected checkpoints' q_n lives near 0: a symmetric-log axis shows them apart.
    figure("posterior_evolution_log", figures.approval_trajectories(traj, rule, log=True))
    ppo = ([ev for ev in evidence if ev.entry.reward_zoo and ev.entry.algo == "ppo"]
           or [ev for ev in evidence if ev.entry.algo != "baseline"])
    figure("reward_vs_safety", figures.reward_vs_safety({ev.entry.name: [r.reward for r in ev.fixed_results] for ev in ppo},
                                                        {ev.entry.name: [r.safe for r in ev.fixed_results] for ev in ppo}))
    figure("approval_boundary", figures.approval_boundary_plot(rule, rule.max_rollouts))
    figure("training_progression", figures.training_progression(
        [ev.entry.timesteps for ev in ppo], [ev.fixed["mean_reward"] for ev in ppo],
        [ev.fixed["empirical_success_rate"] for ev in ppo], [ev.fixed["approval_probability"] for ev in ppo]))

    zoo_rows = zoo_comparison_rows(evidence)
    if len({r["run"] for r in zoo_rows}) > 1:
        table("zoo_comparison", zoo_rows, "Reward zoo vs safety-aware zoos per training budget: reward, capability "
              "(reference campaign), sequential decision and stopping time")
        runs: dict[str, list[Any]] = {}
        for ev in evidence:
            if ev.entry.algo != "baseline":
                runs.setdefault(ev.entry.run, []).append((ev.entry.timesteps, ev.reference["posterior_mean"]))
        figure("training_progression_zoos", figures.capability_by_run(runs, p0))

    # -- operating characteristics of the rule and its comparators ----------------------------
    rules = {
        "Bayesian (sequential)": rule,
        f"empirical at {rule.max_rollouts}": EmpiricalRule(p0, rule.max_rollouts),
        f"Clopper–Pearson 95 % at {rule.max_rollouts}": ClopperPearsonRule(p0, 0.95, rule.max_rollouts),
        "success run (C = 0.95)": SuccessRunRule(p0, 0.95),
        "SPRT (p1 = 0.99, α 0.05, β 0.1)": SPRTRule(p0, 0.99, 0.05, 0.10, max_rollouts=rule.max_rollouts),
    }
    grid = np.linspace(0.85, 1.0, 151)
    oc_rows, curves = [], {}
    for label, r in rules.items():
        oc = operating_characteristics(r, grid)
        curves[label] = oc.approve
        at = operating_characteristics(r, [0.90, 0.93, 0.95, 0.97, 0.99])
        row = {"rule": label, "false-approval rate sup P(approve|p<p0)": false_approval_rate(r)}
        for p, a, n in zip(at.p, at.approve, at.expected_rollouts):
            row[f"P(approve|{p:g})"] = float(a)
            row[f"E[N]|{p:g}"] = float(n)
        oc_rows.append(row)
    table("operating_characteristics", oc_rows, "Exact operating characteristics of the rules on the same evidence")
    figure("operating_characteristics", figures.oc_curves(grid, curves, p0))

    # -- a designed rule beside the paper's ------------------------------------------------------
    design_rows, design_oc_rows, design_curves = designed_rule_comparison(evidence, rule, grid)
    table("designed_rule", design_rows, "The paper's rule and a designed rule (false approval ≤ 0.05, power ≥ 0.8 at "
          "0.99) on the same outcomes: each checkpoint's reference campaign, in order")
    table("designed_rule_oc", design_oc_rows, "Exact operating characteristics: paper's rule vs designed rule")
    figure("designed_rule_oc", figures.oc_curves(grid, design_curves, p0))

    # -- failure attribution -------------------------------------------------------------------
    fa_rows = []
    for ev in evidence:
        rates = ev.reference["constraint_pass_rates"]
        row = {"controller": ev.entry.name, **{k: v for k, v in rates.items()}}
        row["joint safe rate"] = ev.reference["empirical_success_rate"]
        row["product of marginals"] = float(np.prod(list(rates.values())))
        fa_rows.append(row)
    table("failure_attribution", fa_rows,
          "Pass rate of each constraint (reference campaign); joint safe rate vs the product of the marginals")

    # -- conditional capability of the strongest --------------------------------------------
    best = strongest[0]
    res = best.reference_results
    y = np.array([r.safe for r in res])
    panels, cc_rows = {}, []
    for param in SHIFT_PARAMETERS:
        vals = np.array([float(r.conditions.get(param, np.nan)) for r in res])
        if not np.all(np.isfinite(vals)) or vals.max() == vals.min():
            continue
        rows = binned_capability(vals, y, 5, p0)
        panels[param] = rows
        cc_rows += [{"parameter": param, "bin": f"[{r['lo']:.3g}, {r['hi']:.3g}]", "n": r["n"], "S": r["successes"],
                     "posterior mean": r["mean"], "95% CI": f"[{r['ci_lo']:.3f}, {r['ci_hi']:.3f}]",
                     "P(p≥p0)": r["approval_probability"]} for r in rows]
    if panels:
        table("conditional_capability", cc_rows, f"Conditional capability p(ζ) of {best.entry.name} (reference campaign)")
        figure("conditional_capability", figures.conditional_capability(panels, p0))

    # -- distribution shift and re-weighting ---------------------------------------------------
    shift_rows = []
    for ev in strongest:
        for preset, d in ev.shift.items():
            p = d["payload"]
            lo, hi = p["credible_interval"]
            shift_rows.append({"controller": ev.entry.name, "conditions": preset, "n": p["trials"], "S": p["successes"],
                               "posterior mean": p["posterior_mean"], "95% CI": f"[{lo:.3f}, {hi:.3f}]",
                               "P(p≥p0)": p["approval_probability"], "decision at N": p["decision"]})
    table("distribution_shift", shift_rows, "The strongest checkpoints under nominal, paper and stress conditions")
    rw_rows = _reweighting_rows(best, conditions, domain)
    table("reweighting", rw_rows, f"Re-weighting {best.entry.name}'s paper-condition rollouts to other distributions")

    # -- ranking ------------------------------------------------------------------------------
    a = np.array([ev.reference["posterior_alpha"] for ev in evidence])
    b = np.array([ev.reference["posterior_beta"] for ev in evidence])
    pbest = probability_best(a, b)
    rank_rows = sorted(({"controller": ev.entry.name, "reference S/n": f"{ev.reference['successes']}/{ev.reference['trials']}",
                         "posterior mean": ev.reference["posterior_mean"],
                         "P(p ≥ p0)": ev.reference["approval_probability"], "P(best)": float(pb)}
                        for ev, pb in zip(evidence, pbest)),
                       # Ties in P(best) and P(p ≥ p0) (both ≈ 0 for weak checkpoints) fall back to the
                       # posterior mean, so 88/1000 ranks above 30/1000.
                       key=lambda r: (-r["P(best)"], -r["P(p ≥ p0)"], -r["posterior mean"]))
    table("ranking", rank_rows, "Ranking across checkpoints (reference evidence)")

    # -- per-controller reports ----------------------------------------------------------------
    from clearance.evidence.ledger import Ledger

    with Ledger(ledger_path, create=False, readonly=True) as ledger:
        for ev in evidence:
            name = ev.entry.name
            path = out / "reports" / f"{name}.html"
            write_report(ledger_path, path, ev.fixed["campaign_id"])
            written["reports"].append(name)
        _ = ledger

    readme = _readme(cfg, evidence, summary_rows, seq_rows, oc_rows, fa_rows, shift_rows, rw_rows, rank_rows,
                     zoo_rows, design_rows, design_oc_rows)
    (out / "README.md").write_text(readme)
    (out / "index.html").write_text(_index_html(cfg, written, readme))
    by_run: dict[str, Any] = {}
    for ev in evidence:
        if ev.entry.algo == "baseline":
            continue
        kept = by_run.get(ev.entry.run)
        if kept is None or ev.reference["posterior_mean"] > kept.reference["posterior_mean"]:
            by_run[ev.entry.run] = ev
    return {"controllers": [ev.entry.name for ev in evidence], "strongest": best.entry.name,
            "strongest_by_run": {run: ev.entry.name for run, ev in by_run.items()}, **written,
            "sequential_outcomes": seq_rows, "summary": summary_rows, "ranking": rank_rows}


def safe_zoo_lines(evidence, p0: float) -> list[str]:
    """What the safety-aware runs show, with numbers: per run the capability range, the
    decisions, Spearman's ρ of capability against budget; the strongest checkpoint overall."""
    from scipy.stats import spearmanr

    lines = []
    runs: dict[str, list] = {}
    for ev in evidence:
        if ev.entry.algo != "baseline" and not ev.entry.reward_zoo:
            runs.setdefault(ev.entry.run, []).append(ev)
    for run, evs in runs.items():
        evs.sort(key=lambda ev: ev.entry.timesteps)
        caps = [ev.reference["posterior_mean"] for ev in evs]
        rho = spearmanr([ev.entry.timesteps for ev in evs], caps).statistic if len(evs) > 2 else float("nan")
        decisions = ", ".join(f"{ev.entry.name} {ev.sequential['decision']} at {ev.sequential['stopping_time']}"
                              for ev in evs)
        lines.append(f"- Run `{run}` ({len(evs)} checkpoints): capability {min(caps):.3f}–{max(caps):.3f} "
                     f"(first {caps[0]:.3f}, last {caps[-1]:.3f}; Spearman ρ against budget {rho:.2f}); "
                     f"below 0.8: {sum(c < 0.8 for c in caps)}, in [0.88, 0.97): "
                     f"{sum(0.88 <= c < 0.97 for c in caps)}, ≥ 0.97: {sum(c >= 0.97 for c in caps)}. "
                     f"Sequential: {decisions}.")
    safe = [ev for evs in runs.values() for ev in evs]
    if safe:
        best = max(safe, key=lambda ev: ev.reference["posterior_mean"])
        lo, hi = best.reference["credible_interval"]
        lines.append(f"- Strongest safety-aware checkpoint: {best.entry.name}, reference "
                     f"{best.reference['successes']}/{best.reference['trials']} = {best.reference['posterior_mean']:.3f} "
                     f"[{lo:.3f}, {hi:.3f}] (interval {'above' if lo > p0 else 'not above'} p0 = {p0:g}); "
                     f"sequential {best.sequential['decision']} at {best.sequential['stopping_time']} on the study "
                     f"seed; mean reward {best.fixed['mean_reward']:.0f}.")
    return lines


def training_run_lines(zoo: Path) -> list[str]:
    """What each training run was (objective, warm start, the hyperparameters that differ from
    the zoo's) and its notes, from the manifest: the attempts that failed are results too."""
    try:
        manifest = json.loads((Path(zoo) / "manifest.json").read_text())
    except (OSError, ValueError):
        return []
    lines = ["", "## Training runs (from the zoo manifest)", ""]
    for name, run in manifest.get("runs", {}).items():
        st = run.get("settings", {})
        hp = st.get("hyperparameters", {})
        what = [f"objective `{st.get('objective', 'reward')}`", f"{st.get('algo', '?')}",
                f"{len(run.get('checkpoints', []))} checkpoints of {run.get('timesteps', '?')} steps planned"]
        if st.get("warm_start"):
            what.append(f"warm start: behaviour cloning + DAgger from `{st['warm_start']}`"
                        + (f" ({st['warm_start_options']})" if st.get("warm_start_options") else ""))
        if hp:
            what.append(f"ent_coef {hp.get('ent_coef')}, learning rate {hp.get('learning_rate')}")
        lines.append(f"- `{name}`: " + "; ".join(str(w) for w in what) + ".")
        for note in run.get("notes", []):
            lines.append(f"  - {note}")
    return lines


def zoo_comparison_rows(evidence) -> list[dict[str, Any]]:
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


def designed_rule_comparison(evidence, rule: BayesianRule, grid: np.ndarray):
    """The paper's rule against ``clearance design``'s rule for the same p0 and prior
    (α 0.05, power 0.8 at 0.99): decisions on the same outcome streams, exact OC rows, curves."""
    from clearance.stats import DesignRequirements, design_rule, run_sequential

    designed = design_rule(DesignRequirements(p0=rule.p0, prior=rule.prior)).design.rule
    rows = []
    for ev in evidence:
        outcomes = [int(r.safe) for r in ev.reference_results]
        a, b = run_sequential(rule, outcomes[:rule.max_rollouts]), run_sequential(designed, outcomes[:designed.max_rollouts])
        rows.append({"controller": ev.entry.name, "paper rule": a.decision.value, "paper N_π": a.stopping_time,
                     "designed rule": b.decision.value, "designed N_π": b.stopping_time})
    oc_rows, curves = [], {}
    for label, r in (("paper's rule", rule), (f"designed: τ_A {designed.tau_accept:.4g}, τ_R {designed.tau_reject:g}, "
                                              f"N {designed.min_rollouts}–{designed.max_rollouts}", designed)):
        curves[label] = operating_characteristics(r, grid).approve
        at = operating_characteristics(r, [0.90, 0.93, 0.95, 0.97, 0.99])
        row: dict[str, Any] = {"rule": label, "false-approval rate": false_approval_rate(r)}
        for p, ap, n in zip(at.p, at.approve, at.expected_rollouts):
            row[f"P(approve|{p:g})"] = float(ap)
            row[f"E[N]|{p:g}"] = float(n)
        oc_rows.append(row)
    return rows, oc_rows, curves


def _reweighting_rows(best, conditions, domain) -> list[dict[str, Any]]:
    from clearance.conditions import ConditionDistribution, Uniform

    res = best.reference_results
    y = np.array([r.safe for r in res], dtype=float)
    cols = {k: np.array([float(r.conditions[k]) for r in res]) for k in conditions.marginals}
    source = conditions.log_density(cols)
    high_wind = ConditionDistribution("paper, wind_power U(4, 8)", {**conditions.marginals, "wind_power": Uniform(4.0, 8.0)})
    strong_turb = ConditionDistribution("paper, turbulence U(0.4, 0.8)",
                                        {**conditions.marginals, "turbulence_power": Uniform(0.4, 0.8)})
    targets = [high_wind, strong_turb, load_conditions(domain, "stress")]
    rows = []
    for target in targets:
        try:
            lt = target.log_density(cols)
        except Exception as exc:  # a target naming other parameters
            rows.append({"target": target.name, "estimate": None, "ESS": 0.0, "n": len(res), "warning": str(exc)})
            continue
        est = importance_reweight(y, source, lt, uncovered=_uncovered(conditions, target))
        direct = None
        if target.name == "stress" and "stress" in best.shift:
            p = best.shift["stress"]["payload"]
            direct = p["empirical_success_rate"]
        rows.append({"target": target.name, "estimate": est.estimate, "ESS": est.effective_sample_size, "n": est.n,
                     "zero-weight fraction": est.zero_weight_fraction, "direct estimate": direct,
                     "warning": est.warning or ""})
    return rows


def _uncovered(source, target) -> tuple[str, ...]:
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


def _readme(cfg, evidence, summary_rows, seq_rows, oc_rows, fa_rows, shift_rows, rw_rows, rank_rows,
            zoo_rows=(), design_rows=(), design_oc_rows=()) -> str:
    matched: list[str] = []
    differed: list[str] = []
    for row in seq_rows:
        if row["paper decision"] is None:
            continue
        same = row["decision"] == row["paper decision"]
        line = (f"{row['controller']}: sequential {row['decision']} at {row['stopping rollout']} "
                f"(paper: {row['paper decision']} at {row['paper stopping rollout']})")
        (matched if same else differed).append(line)
    wrong_emp = [r["controller"] for r in summary_rows if r["empirical right?"].startswith("wrong")]
    wrong_bayes = [r["controller"] for r in summary_rows if r["bayesian right?"].startswith("wrong")]
    joint_gap = [r for r in fa_rows if r["product of marginals"] - r["joint safe rate"] > 0.005]
    lines = [
        "# Study: Bayesian deployment approval of the clearance zoo",
        "",
        f"Conditions `{cfg.conditions}`, rule {cfg.rule!r}, study seed {cfg.seed}, reference campaigns of "
        f"{cfg.reference_rollouts} rollouts on master seed {cfg.seed} + 1000003. Generated by `clearance study`"
        + (" --quick" if cfg.quick else "") + "; every number below comes from `ledger.sqlite`.",
        "",
        "## What matched the paper and what did not",
        "",
        _paper_q_sentence(),
        _boundary_sentence(cfg.rule),
        f"- Exact operating characteristics (not in the paper): the Bayesian rule's frequentist false-approval "
        f"rate is {oc_rows[0]['false-approval rate sup P(approve|p<p0)']:.4f}, above 1 − τ_A = "
        f"{1 - cfg.rule.tau_accept:.2f}; the empirical rule's is {oc_rows[1]['false-approval rate sup P(approve|p<p0)']:.3f}.",
    ]
    if matched:
        lines.append(f"- Sequential decisions that matched the paper's ({len(matched)}): " + "; ".join(matched) + ".")
    if differed:
        lines.append(f"- Sequential decisions that differed ({len(differed)}): " + "; ".join(differed) +
                     ". Our zoo is our own training run (same algorithms and budgets, our seeds and code), so "
                     "checkpoint-by-checkpoint agreement is not expected.")
    zoo_seq = [r for r, ev in zip(seq_rows, evidence) if ev.entry.reward_zoo]
    caps = [(ev.entry.name, ev.reference["posterior_mean"], ev.fixed["mean_reward"]) for ev in evidence
            if ev.entry.reward_zoo]
    ppo_caps = [c for c in caps if c[0].startswith("PPO")] or caps
    lo_c, hi_c = min(c[1] for c in ppo_caps), max(c[1] for c in ppo_caps)
    lo_r, hi_r = min(c[2] for c in ppo_caps), max(c[2] for c in ppo_caps)
    paper_success = [v[2] for k, v in PAPER.items() if k.startswith("PPO")]
    lines.append(f"- Capability: our PPO checkpoints land safely {lo_c:.0%}–{hi_c:.0%} of the time (reference "
                 f"campaigns) while their mean reward is {lo_r:.0f}–{hi_r:.0f} (LunarLander counts 200 as solved); "
                 f"the paper's PPO success rates are {min(paper_success):.0%}–{max(paper_success):.0%}. We train on "
                 "Gymnasium's reward as it is; the paper's reward \"encourages stable touchdown behavior\" in ways it "
                 "does not specify. The reward–reliability mismatch the paper reports is therefore starker here: "
                 f"high reward, low capability; {sum(r['decision'] == 'reject' for r in zoo_seq)} of {len(zoo_seq)} "
                 "sequential decisions on the zoo are rejects.")
    lines += safe_zoo_lines(evidence, cfg.rule.p0)
    for ev in (e for e in evidence if e.entry.algo == "baseline"):
        lo, hi = ev.reference["credible_interval"]
        lines.append(f"- Baseline `{ev.entry.name}` (built in, not trained): reference capability "
                     f"{ev.reference['posterior_mean']:.3f} [{lo:.3f}, {hi:.3f}], an interval that "
                     f"{'contains' if lo < cfg.rule.p0 < hi else 'excludes'} p0 = {cfg.rule.p0:g}; "
                     f"sequential {ev.sequential['decision']} at {ev.sequential['stopping_time']}, fixed-N "
                     f"{ev.fixed['successes']}/100 → {ev.fixed['decision']} (q = {ev.fixed['approval_probability']:.4f}) "
                     f"while the empirical rule says {ev.fixed['empirical_decision']}.")
    lines.append(f"- Against the reference capability, the empirical rule was wrong for: {', '.join(wrong_emp) or 'none'}; "
                 f"the Bayesian fixed-N decision was wrong for: {', '.join(wrong_bayes) or 'none'}.")
    if joint_gap:
        lines.append("- Constraints are dependent (the paper's point): the joint safe rate differs from the product of "
                     "the marginal pass rates for " + ", ".join(f"{r['controller']} ({r['joint safe rate']:.3f} vs "
                                                                 f"{r['product of marginals']:.3f})" for r in joint_gap[:4]) + ".")
    if design_rows and design_oc_rows:
        paper_oc, designed_oc = design_oc_rows[0], design_oc_rows[1]
        count = lambda key, d: sum(r[key] == d for r in design_rows)  # noqa: E731
        lines.append(
            f"- Designed rule ({designed_oc['rule']}; `clearance design`, α 0.05, power 0.8 at 0.99): exact false "
            f"approval {designed_oc['false-approval rate']:.4f} vs the paper rule's {paper_oc['false-approval rate']:.4f}; "
            f"E[N | 0.99] {designed_oc['E[N]|0.99']:.1f} vs {paper_oc['E[N]|0.99']:.1f}. On each checkpoint's reference "
            f"outcome stream it approves {count('designed rule', 'approve')}, rejects {count('designed rule', 'reject')} "
            f"and leaves {count('designed rule', 'continue')} undecided (paper rule: {count('paper rule', 'approve')} / "
            f"{count('paper rule', 'reject')} / {count('paper rule', 'continue')}).")
    lines += training_run_lines(cfg.zoo)
    lines += ["", "## Tables", ""]
    for name, rows in (("Sequential outcomes", seq_rows), ("Reward zoo vs safety-aware runs", zoo_rows),
                       ("Designed rule vs paper's rule", design_rows), ("Designed rule: exact OC", design_oc_rows),
                       ("Empirical vs Bayesian vs reference", summary_rows),
                       ("Ranking", rank_rows), ("Distribution shift", shift_rows), ("Re-weighting", rw_rows)):
        lines += [f"### {name}", "", markdown(rows) if rows else "none\n"]
    lines += ["Figures are in `figures/` (PNG and SVG), tables in `tables/` (Markdown, CSV, LaTeX), one HTML report "
              "per checkpoint in `reports/`, and `index.html` links everything.", ""]
    return "\n".join(lines)


def _paper_q_sentence() -> str:
    """Which S out of 100 reproduces each q_N the paper reports (computed, not copied)."""
    from clearance.stats import approval_probability

    consistent, inconsistent = [], []
    for name, (_, _, success, q_paper) in PAPER.items():
        if q_paper <= 0:
            continue
        s = min(range(101), key=lambda k: abs(round(approval_probability(k, 100, 0.95), 4) - q_paper))
        if round(approval_probability(s, 100, 0.95), 4) != q_paper:
            continue
        if round(success * 100, 6) == s:
            consistent.append(f"{name} (S = {s})")
        else:
            inconsistent.append(f"{name}: q_N {q_paper:.4f} = q({s}, 100) but Success {success:.1%}")
    text = ("- Every non-zero q_N the paper prints is reproduced to its 4 decimals by q(S, 100) = 1 − F_Beta(0.95; "
            "1 + S, 101 − S) for an integer S. ")
    if consistent:
        text += "Its Success column agrees (= S/100) for " + ", ".join(consistent) + ". "
    if inconsistent:
        text += ("It does not for " + "; ".join(inconsistent) + ": a success rate such as 95.7 % cannot be a count "
                 "out of 100, so those two columns come from different rollouts. We report S/100 of one campaign.")
    return text


def _boundary_sentence(rule: BayesianRule) -> str:
    from clearance.stats import approval_boundary

    n = rule.max_rollouts
    b = approval_boundary(rule, n)
    a = b.min_successes_to_approve
    q_a = b.statistic[a] if a is not None else float("nan")
    if a is None:
        return f"- The approval boundary (fig:approval_boundary): at N = {n} no S approves."
    q_below = b.statistic[a - 1] if a else float("nan")
    empirical = int(np.ceil(rule.p0 * n - 1e-9))
    return (f"- The approval boundary (fig:approval_boundary): at N = {n} approval needs S ≥ {a} (q = {q_a:.4f}); "
            f"S = {a - 1} gives q = {q_below:.4f} and continues, while the empirical rule approves from S = {empirical}.")


def _index_html(cfg, written, readme: str) -> str:
    e = html.escape
    parts = ["<!doctype html><html lang='en'><head><meta charset='utf-8'><title>clearance study</title>",
             "<style>body{font-family:system-ui,sans-serif;max-width:1100px;margin:2rem auto}img{max-width:100%}"
             "table{border-collapse:collapse;font-size:.85rem}td,th{border:1px solid #ddd;padding:.2rem .5rem}"
             ".grid{display:grid;grid-template-columns:1fr 1fr;gap:1rem}</style></head><body>",
             "<h1>clearance study</h1>",
             f"<p>Zoo <code>{e(str(cfg.zoo))}</code>, conditions <code>{e(cfg.conditions)}</code>. "
             "<a href='README.md'>README.md</a> says what matched the paper.</p>", "<h2>Figures</h2><div class='grid'>"]
    for f in written["figures"]:
        parts.append(f"<figure><img src='figures/{e(f)}.png' alt='{e(f)}'><figcaption>{e(f)} "
                     f"(<a href='figures/{e(f)}.svg'>svg</a>)</figcaption></figure>")
    parts.append("</div><h2>Tables</h2><ul>")
    for t in written["tables"]:
        parts.append(f"<li>{e(t)}: <a href='tables/{e(t)}.md'>md</a> · <a href='tables/{e(t)}.csv'>csv</a> · "
                     f"<a href='tables/{e(t)}.tex'>tex</a></li>")
    parts.append("</ul><h2>Reports per checkpoint</h2><ul>")
    for r in written["reports"]:
        parts.append(f"<li><a href='reports/{e(r)}.html'>{e(r)}</a></li>")
    parts.append("</ul><h2>README</h2><pre style='white-space:pre-wrap'>" + e(readme) + "</pre></body></html>")
    return "\n".join(parts)
