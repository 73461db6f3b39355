"""Tables, figures, README and index of a study (regenerated from its evidence every run).

The analyses are ``clearance.study.analysis``'s rows; this module only writes them out.
"""

from __future__ import annotations

import html
import json
import multiprocessing as mp
import signal
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clearance._json import json_default
from clearance._machine import default_workers
from clearance.report import figures
from clearance.report.html import write_report
from clearance.report.study_readme import study_readme
from clearance.report.tables import write_table
from clearance.stats import PosteriorRule
from clearance.study import analysis

if TYPE_CHECKING:
    from clearance.conditions import ConditionDistribution
    from clearance.domains.base import Domain
    from clearance.study.protocol import ControllerEvidence, StudyConfig, StudyResult


def write_study(result: StudyResult) -> dict[str, Any]:
    """Write everything a study shows into ``result.config.out``; returns a summary (also study.json)."""
    summary = write_outputs(result.config, result.evidence, result.strongest, result.conditions, result.domain,
                            result.ledger_path, result.falsification, result.sensitivity)
    summary["wall_seconds"] = result.wall_seconds
    (result.config.out / "study.json").write_text(json.dumps(summary, indent=1, default=json_default) + "\n")
    return summary


class _Outputs:
    """The study folder being written: tables, figures and reports, with what was written."""

    def __init__(self, out: Path) -> None:
        self.out = out
        for sub in ("tables", "figures", "reports"):
            (out / sub).mkdir(exist_ok=True)
        self.written: dict[str, list[str]] = {"tables": [], "figures": [], "reports": []}
        self.rows: dict[str, list[dict[str, Any]]] = {}

    def table(self, name: str, rows: list[dict[str, Any]], caption: str, label: str = "") -> None:
        self.rows[name] = rows
        write_table(self.out / "tables" / name, rows, caption=caption, label=label)
        self.written["tables"].append(name)

    def figure(self, name: str, fig: Any) -> None:
        figures.save(fig, self.out / "figures" / name)
        self.written["figures"].append(name)


def write_outputs(cfg: StudyConfig, evidence: list[ControllerEvidence], strongest: list[ControllerEvidence],
                  conditions: ConditionDistribution, domain: Domain, ledger_path: Path,
                  falsification: list[dict[str, Any]] | None = None,
                  sensitivity: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    o = _Outputs(cfg.out)
    rule: PosteriorRule = cfg.rule
    _parameter_tables(o, rule, domain)
    _outcome_outputs(o, cfg, evidence)
    _rule_outputs(o, evidence, rule)
    best = strongest[0]
    o.table("failure_attribution", analysis.attribution_rows(evidence),
            "Pass rate of each constraint (reference campaign); joint safe rate vs the product of the marginals")
    panels, cc_rows = analysis.conditional_capability(best, rule.p0)
    if panels:
        o.table("conditional_capability", cc_rows, f"Conditional capability p(ζ) of {best.entry.name} (reference campaign)")
        o.figure("conditional_capability", figures.conditional_capability(panels, rule.p0))
    o.table("distribution_shift", analysis.shift_rows(strongest),
            "The strongest checkpoints under nominal, paper and stress conditions")
    o.table("reweighting", analysis.reweighting_rows(best, conditions, domain),
            f"Re-weighting {best.entry.name}'s paper-condition rollouts to other distributions")
    o.table("ranking", analysis.ranking_rows(evidence), "Ranking across checkpoints (reference evidence)")
    if falsification:
        o.table("falsification", falsification,
                f"Falsification ({cfg.falsify_budget} rollouts) vs plain sampling, the importance-sampling estimate of "
                f"P(fail) vs the reference, and the approval under the emitted stress conditions")
    if sensitivity:
        o.table("sensitivity", sensitivity,
                f"What drives failures: Sobol' indices of the safety margin and the failure indicator of "
                f"{sensitivity[0]['controller']} ({cfg.sensitivity_samples} design rows; the nuisance as one more input)")
    _write_reports(o, cfg, ledger_path, evidence)
    readme = study_readme(cfg, evidence, o.rows)
    (o.out / "README.md").write_text(readme)
    (o.out / "index.html").write_text(_index_html(cfg, o.written, readme))
    return {"controllers": [ev.entry.name for ev in evidence], "strongest": best.entry.name,
            "strongest_by_run": analysis.strongest_by_run(evidence), **o.written,
            "sequential_outcomes": o.rows["sequential_outcomes"], "summary": o.rows["training_progression_summary"],
            "ranking": o.rows["ranking"]}


def _write_reports(o: _Outputs, cfg: StudyConfig, ledger_path: Path, evidence: list[ControllerEvidence]) -> None:
    """One campaign report per checkpoint, ``cfg.workers`` at a time. They are independent, read
    the ledger only, and are most of a re-rendered study's time (~2 s each; the full study has
    53). The processes are forked as the rollout workers are, on the local backend only: a process
    that runs Ray's threads is not forked (``tests/rollout/test_ray_backend.py``)."""
    jobs = [(ledger_path, o.out / "reports" / f"{ev.entry.name}.html", ev.fixed["campaign_id"]) for ev in evidence]
    processes = min(len(jobs), cfg.workers or default_workers(), default_workers())  # capped as the workers are
    if processes <= 1 or cfg.backend is not None:
        for job in jobs:
            write_report(*job)
    else:
        pool = ProcessPoolExecutor(processes, mp_context=mp.get_context("fork"), initializer=_report_process)
        try:
            list(pool.map(write_report, *zip(*jobs)))
        finally:  # interrupted, or a report refused: the reports not yet started are not
            pool.shutdown(wait=True, cancel_futures=True)
    o.written["reports"] += [ev.entry.name for ev in evidence]


def _report_process() -> None:
    """A report process leaves the signals to the command that started it (which stops it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)


def _parameter_tables(o: _Outputs, rule: PosteriorRule, domain: Domain) -> None:
    taus = rule.q_thresholds()
    deciding = ([{"parameter": "tau_A", "value": taus[0], "description": "Posterior approval threshold"},
                 {"parameter": "tau_R", "value": taus[1], "description": "Posterior rejection threshold"}]
                if taus is not None else
                [{"parameter": "boundary", "value": rule.thresholds_text(), "description": "Failure boundary table"}])
    o.table("validation_parameters", [
        {"parameter": "p0", "value": rule.p0, "description": "Deployment reliability threshold"},
        *deciding,
        {"parameter": "(alpha0, beta0)", "value": f"({rule.prior.alpha:g}, {rule.prior.beta:g})",
         "description": "Beta prior hyperparameters"},
        {"parameter": "N_min", "value": rule.min_rollouts, "description": "Minimum decision rollout count"},
        {"parameter": "N_max", "value": rule.max_rollouts, "description": "Maximum rollout-validation horizon"},
    ], "Bayesian deployment-validation parameters", "tab:validation_parameters")
    o.table("safety_thresholds", [{"constraint": c.name, "requirement": c.text()} for c in domain.default_spec().constraints],
            "Touchdown safety thresholds (normalized observation units)", "tab:safety_thresholds")


def _outcome_outputs(o: _Outputs, cfg: StudyConfig, evidence: list[ControllerEvidence]) -> None:
    """Sequential outcomes, empirical vs Bayesian, and the paper's figures."""
    rule: PosteriorRule = cfg.rule
    seq_rows, summary_rows = analysis.outcome_rows(evidence, rule.p0)
    o.table("sequential_outcomes", seq_rows, "Sequential outcomes per checkpoint (ours beside the paper's)",
            "tab:sequential_validation_outcomes")
    o.table("training_progression_summary", summary_rows,
            f"Empirical vs Bayesian on the fixed {rule.max_rollouts}-rollout campaign, against the reference capability "
            f"({cfg.reference_rollouts} rollouts on another seed)", "tab:training_progression_summary")
    traj = {ev.entry.name: ([t["n"] for t in ev.sequential["trajectory"]],
                            [t["approval_probability"] for t in ev.sequential["trajectory"]]) for ev in evidence}
    o.figure("posterior_evolution", figures.approval_trajectories(traj, rule))
    # The rejected checkpoints' q_n lives near 0: a symmetric-log axis shows them apart.
    o.figure("posterior_evolution_log", figures.approval_trajectories(traj, rule, log=True))
    ppo = ([ev for ev in evidence if ev.entry.reward_zoo and ev.entry.algo == "ppo"]
           or [ev for ev in evidence if ev.entry.algo != "baseline"])
    o.figure("reward_vs_safety", figures.reward_vs_safety({ev.entry.name: [r.reward for r in ev.fixed_results] for ev in ppo},
                                                          {ev.entry.name: [r.safe for r in ev.fixed_results] for ev in ppo}))
    o.figure("approval_boundary", figures.approval_boundary_plot(rule, rule.max_rollouts))
    o.figure("training_progression", figures.training_progression(
        [ev.entry.timesteps for ev in ppo], [ev.fixed["mean_reward"] for ev in ppo],
        [ev.fixed["empirical_success_rate"] for ev in ppo], [ev.fixed["approval_probability"] for ev in ppo]))
    zoo_rows = analysis.zoo_comparison_rows(evidence)
    o.rows["zoo_comparison"] = zoo_rows
    if len({r["run"] for r in zoo_rows}) > 1:
        o.table("zoo_comparison", zoo_rows, "Reward zoo vs safety-aware zoos per training budget: reward, capability "
                "(reference campaign), sequential decision and stopping time")
        o.figure("training_progression_zoos", figures.capability_by_run(analysis.capability_by_run(evidence), rule.p0))


def _rule_outputs(o: _Outputs, evidence: list[ControllerEvidence], rule: PosteriorRule) -> None:
    """Exact operating characteristics of the rule and its comparators, and a designed rule beside it."""
    oc_rows, curves = analysis.operating_rows(analysis.comparator_rules(rule),
                                              rate_label="false-approval rate sup P(approve|p<p0)")
    o.table("operating_characteristics", oc_rows, "Exact operating characteristics of the rules on the same evidence")
    o.figure("operating_characteristics", figures.oc_curves(analysis.OC_GRID, curves, rule.p0))
    design_rows, design_oc_rows, design_curves = analysis.designed_rule_comparison(evidence, rule)
    o.table("designed_rule", design_rows, "The paper's rule, a designed rule and the optimal boundary table (false "
            "approval ≤ 0.05, power ≥ 0.8 at 0.99) on the same outcomes: each checkpoint's reference campaign, in order")
    o.table("designed_rule_oc", design_oc_rows,
            "Exact operating characteristics: paper's rule vs designed rule vs optimal table")
    o.figure("designed_rule_oc", figures.oc_curves(analysis.OC_GRID, design_curves, rule.p0))


def _index_html(cfg: StudyConfig, written: dict[str, list[str]], readme: str) -> str:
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
