"""The campaign report: one self-contained HTML file (images embedded as data URIs).

Every string that came from a user or a file (controller names, paths, conditions, error
messages) goes through ``html.escape``; the page runs no script.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from clearance._format import fmt_prob
from clearance.evidence.campaigns import Campaign
from clearance.evidence.ledger import Ledger
from clearance.evidence.records import RolloutResult
from clearance.report import figures
from clearance.report.html_parts import CSS, e, fmt, png_img, rows_table
from clearance.stats import PosteriorRule, approval_boundary, predictive_probability, run_sequential
from clearance.study import failures

if TYPE_CHECKING:
    from clearance.runs.stills import Still

#: The report lists at most this many failed rollouts (the ledger export has them all).
MAX_FAILED_ROWS = 200


def _audit_text(audit: dict | None) -> str:
    if audit is None:
        return "never audited: run clearance audit LEDGER"
    n, bad = len(audit["checked"]), audit["mismatches"]
    if not audit.get("chained"):
        return (f"{audit['at']}: recorded before audits were chained (schema 4), so it proves nothing: "
                "run clearance audit LEDGER again")
    if not bad and not audit.get("current"):
        return f"{audit['at']}: {n} rows re-simulated clean, but rows were written since: run clearance audit again"
    if not bad:
        return f"{audit['at']}: {n} rows re-simulated from their seeds, every field identical"
    return f"{audit['at']}: FAILED, {len(bad)} differences in {n} re-simulated rows (first: {bad[0]})"


def _banner(campaign: Campaign, rule: PosteriorRule, s: int, n: int, decision: str) -> str:
    """The decision with the rule, n, S, q and what approval would need (approval_boundary, predict)."""
    post = rule.prior.update(s, n)
    q, risk = post.approval_probability(rule.p0), post.false_approval_risk(rule.p0)
    label = "INCONCLUSIVE (continue)" if decision == "continue" and n >= rule.max_rollouts else decision.upper()
    if campaign.status == "unverified":  # an unchained (schema-1) ledger: nothing shows its rows were not edited
        label = f"UNVERIFIED {label} (from a schema-1 ledger with no digest chain: clearance audit --all verifies it)"
    need = approval_boundary(rule, rule.max_rollouts).min_successes_to_approve
    if decision == "approve":
        next_step = "approved: q reached τ_A"
    elif need is None:
        next_step = f"no S approves at N_max = {rule.max_rollouts} under this rule"
    elif decision == "continue" and n < rule.max_rollouts:
        pp = predictive_probability(rule, s, n)
        next_step = (f"approve needs ≥ {need} of {rule.max_rollouts}; P(approve by N_max) = {fmt_prob(pp.approve)}, "
                     f"P(reject) = {fmt_prob(pp.reject)}")
    else:
        next_step = f"approve would need ≥ {need} safe of {rule.max_rollouts} (here {s} of {n})"
    return (f"<div class='banner {e(decision)}'>{e(label)} — S = {s} of n = {n}, q = P(p ≥ {rule.p0:g} | evidence) = "
            f"{e(fmt_prob(q, risk))}, false-approval risk {e(fmt_prob(risk, q))}<br>"
            f"<span style='font-weight:400;font-size:1rem'>rule: {e(rule.thresholds_text())}, "
            f"Beta({rule.prior.alpha:g}, {rule.prior.beta:g}) prior · "
            f"{e(next_step)} · campaign {campaign.id}, {e(campaign.mode)}, status {e(campaign.status)}</span></div>")


def _evidence(ledger: Ledger, campaign: Campaign, rule: PosteriorRule, used: list[RolloutResult],
              results: list[RolloutResult]) -> str:
    s = sum(r.safe for r in used)
    post = rule.prior.update(s, len(used))
    ci = post.credible_interval(0.95)
    name = campaign.controller_name
    rows: list[dict[str, Any]] = [
        {"quantity": "rollouts used n", "value": len(used)}, {"quantity": "safe S", "value": s},
        {"quantity": "unsafe F", "value": len(used) - s},
        {"quantity": "empirical success p̂", "value": (s / len(used)) if used else None},
        {"quantity": "prior", "value": f"Beta({rule.prior.alpha:g}, {rule.prior.beta:g})"},
        {"quantity": "posterior", "value": f"Beta({post.alpha:g}, {post.beta:g})"},
        {"quantity": "95 % credible interval", "value": f"[{ci[0]:.4f}, {ci[1]:.4f}]"},
        {"quantity": "p0", "value": f"{rule.p0:g}"},
        {"quantity": "rule", "value": rule.thresholds_text()},
        {"quantity": "stopping time N_π", "value": campaign.stopping_time},
        {"quantity": "master seed", "value": campaign.master_seed},
        {"quantity": "rollouts in the ledger", "value": len(results)},
        {"quantity": "controller", "value": f"{name} ({campaign.controller.get('kind')}, sha256 "
                                            f"{campaign.controller.get('sha256', '')[:16]}…)"},
        {"quantity": "controller spec", "value": campaign.controller.get("spec")},
        {"quantity": "domain / conditions / spec", "value": f"{campaign.domain} / "
                                                           f"{campaign.conditions.get('name')} / {campaign.spec.get('name')}"},
        {"quantity": "software", "value": ", ".join(f"{k} {v}" for k, v in campaign.versions.items())},
        {"quantity": "last audit (clearance audit)", "value": _audit_text(ledger.last_audit(campaign.id))},
    ]
    return "<h2>Evidence</h2>" + rows_table(rows)


def _trajectory(campaign: Campaign, rule: PosteriorRule, used: list[RolloutResult]) -> str:
    """q_n over every rollout the decision used; in fixed mode, all N_max with the sequential stop marked."""
    y = np.cumsum([int(r.safe) for r in used])
    n = list(range(1, len(used) + 1))
    qs = [rule.statistic(int(y[k - 1]), k) for k in n]
    stop = run_sequential(rule, [int(r.safe) for r in used]).stopping_time if campaign.mode == "fixed" else None
    s = int(y[-1]) if len(y) else 0
    post = rule.prior.update(s, len(used))
    traj = figures.approval_trajectories({campaign.controller_name: (n, qs)}, rule, stopping_time=stop) if n else None
    dens = figures.posterior_density(post.alpha, post.beta, rule.p0, prior=(rule.prior.alpha, rule.prior.beta))
    out = ["<h2>Approval probability and posterior</h2><div class='grid'>"]
    if traj is not None:
        out.append(png_img(figures.to_png_bytes(traj), "approval probability trajectory"))
    out.append(png_img(figures.to_png_bytes(dens), "posterior density") + "</div>")
    return "".join(out)


def _constraints(campaign: Campaign, used: list[RolloutResult]) -> str:
    cons = list(used[0].flags) if used else []
    s = sum(r.safe for r in used)
    rows: list[dict[str, Any]] = [{"constraint": c, "pass rate": np.mean([r.flags.get(c, False) for r in used]),
                                   "failures": sum(not r.flags.get(c, False) for r in used)} for c in cons]
    spec_text = {c.get("name"): c for c in campaign.spec.get("constraints", [])}
    for r in rows:
        d = spec_text.get(r["constraint"], {})
        r["requirement"] = ", ".join(f"{k} {v}" for k, v in d.items() if k != "name")
    if used and cons:
        marg = float(np.prod([r["pass rate"] for r in rows]))
        rows.append({"constraint": "all (joint safe)", "pass rate": s / len(used), "failures": len(used) - s,
                     "requirement": f"product of marginals would be {marg:.4f}"})
    ends = Counter(r.end_reason for r in used)
    return ("<h2>Per-constraint breakdown</h2>" + rows_table(rows, ["constraint", "requirement", "pass rate", "failures"]) +
            "<h2>End reasons</h2>" + rows_table([{"end reason": k, "rollouts": v} for k, v in sorted(ends.items())]))


def _failure_analysis(rule: PosteriorRule, used: list[RolloutResult]) -> str:
    """Where failures happen: safe rate per bin of every varying parameter, the parameter each
    constraint's failures concentrate in, and a map over the two most influential."""
    out = ["<h2>Where failures happen</h2>"]
    if not used or all(r.safe for r in used):
        return out[0] + "<p class='note'>No failed rollout in the evidence.</p>"
    panels = failures.safe_rate_by_parameter(used, rule.p0, prior=rule.prior)
    if panels:
        out.append(png_img(figures.to_png_bytes(figures.failure_panels(panels, rule.p0)), "safe rate by operating condition"))
    out.append("<h3>Per constraint: the parameter its failures concentrate in</h3>")
    out.append(rows_table(failures.failure_concentration(used)) +
               "<p class='note'>shift: (mean among the rollouts that violated the constraint − mean among the others) "
               "/ standard deviation over all rollouts.</p>")
    top = failures.most_influential(used)
    if len(top) == 2:
        m = failures.failure_map(used, top[0], top[1])
        out.append(png_img(figures.to_png_bytes(figures.failure_map_plot(m)), "failure map"))
    return "".join(out)


def _failed_rollouts(campaign: Campaign, used: list[RolloutResult], ledger_path: str,
                     stills: Mapping[int, Still]) -> str:
    failed = [r for r in used if not r.safe]
    rows = failures.failed_rollout_rows(used, campaign.spec, ledger_path, campaign.id, MAX_FAILED_ROWS)
    more = (f"<p class='note'>… and {len(failed) - len(rows)} more (all of them: <code>clearance ledger LEDGER "
            f"--campaign {campaign.id} --export failed.csv</code>).</p>") if len(failed) > len(rows) else ""
    pics = "".join(f"<figure>{png_img(still.png, still.caption)}<figcaption>{e(still.caption)}</figcaption></figure>"
                   for still in stills.values())
    return (f"<h2>Failed rollouts ({len(failed)})</h2>" + (f"<div class='grid'>{pics}</div>" if pics else "") +
            rows_table(rows) + more)


def _regimes(rule: PosteriorRule, used: list[RolloutResult], regimes: str, campaign: Campaign) -> str:
    """Each regime's posterior beside the pooled one, and the regime that blocks approval
    (``runs/regimes.py``: the hierarchical model over the rows grouped by their ζ, or by their
    component of a mixture G: the campaign's recorded conditions and master seed)."""
    from clearance.conditions import parse_distribution
    from clearance.runs.regimes import parse_regimes, regime_verdict

    g = parse_distribution(campaign.conditions["name"], campaign.conditions["parameters"])
    bins = parse_regimes(regimes)
    bins.check_conditions(g)
    v = regime_verdict(used, len(used), rule, bins.bound(g, campaign.master_seed))
    rows: list[dict[str, Any]] = []
    for label, s, n, fit, mean in zip(v.labels, v.successes, v.trials, v.fit, v.mean):
        alone = rule.prior.update(s, n)
        rows.append({"regime": label, "S / n": f"{s} / {n}", f"P(p ≥ {rule.p0:g}), pooled": fit,
                     "posterior mean, pooled": mean, f"P(p ≥ {rule.p0:g}), this regime alone": alone.approval_probability(rule.p0)})
    total = sum(v.successes), sum(v.trials)
    pooled = rule.prior.update(*total)
    rows.append({"regime": "all regimes as one (the campaign's evidence)", "S / n": f"{total[0]} / {total[1]}",
                 f"P(p ≥ {rule.p0:g}), pooled": pooled.approval_probability(rule.p0), "posterior mean, pooled": pooled.mean})
    return (f"<h2>Every regime of {e(v.parameter)}: {e(v.decision.upper())}</h2>"
            f"<p>P(p ≥ {rule.p0:g} in every regime | evidence) = {fmt(v.all_fit)}; the regime that blocks approval: "
            f"<b>{e(v.blocking)}</b>. A hierarchical Beta–binomial model (partial pooling), exact on a grid.</p>"
            + rows_table(rows))


def campaign_report(ledger: Ledger, campaign_id: int | None = None, stills: Mapping[int, Still] | None = None,
                    regimes: str | None = None) -> str:
    """The report of a campaign; ``stills`` maps failed rollout indices to the still of the
    moment each failed (``runs/stills.py``); ``regimes`` (``PARAM:EDGES``) adds each regime's
    posterior and the one that blocks approval — by default, for a campaign that stopped on its
    regimes, those it stopped on."""
    campaign = ledger.campaign(campaign_id)
    if campaign.is_search:
        from clearance.report.search import search_report

        return search_report(ledger, campaign)
    results = list(ledger.rollouts(campaign.id))
    rule = campaign.decision_rule()
    used = campaign.used(results)
    s = sum(int(r.safe) for r in used)
    decision = campaign.decision or "continue"
    name = campaign.controller_name
    parts = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>clearance report — {e(name)}</title><style>{CSS}</style></head><body>",
             f"<h1>Deployment validation of <code>{e(name)}</code></h1>",
             _banner(campaign, rule, s, len(used), decision),
             _evidence(ledger, campaign, rule, used, results),
             _trajectory(campaign, rule, used)]
    if len(used) < rule.max_rollouts and decision == "continue" and used:
        pp = predictive_probability(rule, s, len(used))
        parts.append("<h2>If validation continues to N_max</h2>")
        parts.append(png_img(figures.to_png_bytes(figures.predictive_bars(pp.approve, pp.reject, pp.undecided)),
                          "predictive probability"))
        parts.append(f"<p class='note'>Expected additional rollouts: {pp.expected_additional_rollouts:.1f}.</p>")
    stopped_on = campaign.regime_stopping
    regimes = regimes or (stopped_on.split if stopped_on is not None else None)  # the split it stopped on
    if regimes:
        parts.append(_regimes(rule, used, regimes, campaign))
    parts.append(_constraints(campaign, used))
    parts.append(_failure_analysis(rule, used))
    from clearance.report.search import sensitivity_beside

    parts.append(sensitivity_beside(ledger, campaign))
    parts.append(_failed_rollouts(campaign, used, str(ledger.path), stills or {}))
    parts.append("<h2>Reward is not safety</h2>")
    parts.append(png_img(figures.to_png_bytes(figures.reward_vs_safety({name: [r.reward for r in used]},
                                                                      {name: [r.safe for r in used]})),
                      "reward vs safety"))
    parts.append("<h2>Operating-condition distribution</h2>" +
                 rows_table(failures.distribution_rows(campaign.conditions), ["parameter", "law", "range"]))
    parts.append("</body></html>")
    return "\n".join(parts)


def check_reportable(ledger_path: str | Path, campaign_id: int | None = None) -> None:
    """Refuse now what the report of campaign ``campaign_id`` would refuse when it reads the
    campaign and its last audit (an id the ledger lacks, an audit record edited, inserted or
    removed), so that nothing is replayed for its stills first."""
    with Ledger(ledger_path, create=False, readonly=True) as ledger:
        ledger.last_audit(ledger.campaign(campaign_id).id)


def write_report(ledger_path: str | Path, out: str | Path, campaign_id: int | None = None,
                 stills: Mapping[int, Still] | None = None, regimes: str | None = None) -> Path:
    """Write the report of a campaign; ``stills``: images of failed rollouts, made by
    ``runs/stills.py`` (the report replays nothing); ``regimes``: as :func:`campaign_report`."""
    out = Path(out)
    with Ledger(ledger_path, create=False, readonly=True) as ledger:
        text = campaign_report(ledger, campaign_id, dict(stills or {}), regimes)
    out.write_text(text, encoding="utf-8")
    return out
