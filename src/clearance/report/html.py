"""The campaign report: one self-contained HTML file (images embedded as data URIs).

Every string that came from a user or a file (controller names, paths, conditions, error
messages) goes through ``html.escape``; the page runs no script.
"""

from __future__ import annotations

import base64
import html
import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from clearance.evidence.ledger import Campaign, Ledger
from clearance.evidence.records import RolloutResult
from clearance.report import figures
from clearance.stats import BayesianRule, BetaPrior, predictive_probability, run_sequential
from clearance.stats.conditional import binned_capability

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2rem auto;max-width:1100px;color:#222}
h1{font-size:1.5rem} h2{font-size:1.15rem;border-bottom:1px solid #ddd;padding-bottom:.2rem;margin-top:2rem}
.banner{padding:1rem 1.4rem;border-radius:8px;color:#fff;font-size:1.3rem;font-weight:600}
.approve{background:#1b7f3b}.reject{background:#b3261e}.continue{background:#9a6b00}
table{border-collapse:collapse;font-size:.9rem} td,th{border:1px solid #ddd;padding:.25rem .6rem;text-align:left}
th{background:#f5f5f5} .grid{display:grid;grid-template-columns:1fr 1fr;gap:1rem} img{max-width:100%}
.note{color:#555;font-size:.9rem} code{background:#f3f3f3;padding:0 .2rem}
"""


#: The report lists at most this many failed rollouts (the ledger export has them all).
MAX_FAILED_ROWS = 200


def e(value: Any) -> str:
    """Escape anything for HTML text or attribute context."""
    return html.escape(str(value), quote=True)


def _img(png: bytes, alt: str) -> str:
    return f'<img alt="{e(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'


def _table(rows: list[dict[str, Any]], columns: list[str] | None = None) -> str:
    if not rows:
        return "<p class='note'>none</p>"
    cols = columns or list(rows[0])
    head = "".join(f"<th>{e(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{e(_fmt(r.get(c)))}</td>" for c in cols) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if v is None:
        return "—"
    return str(v)


def rule_of(campaign: Campaign) -> BayesianRule:
    r = campaign.rule
    return BayesianRule(r["p0"], r["tau_accept"], r["tau_reject"], BetaPrior(r["prior_alpha"], r["prior_beta"]),
                        r["min_rollouts"], r["max_rollouts"])


def _audit_text(audit: dict | None) -> str:
    if audit is None:
        return "never audited: run clearance audit LEDGER"
    n, bad = len(audit["checked"]), audit["mismatches"]
    if not bad:
        return f"{audit['at']}: {n} rows re-simulated from their seeds, every field identical"
    return f"{audit['at']}: FAILED, {len(bad)} differences in {n} re-simulated rows (first: {bad[0]})"


def campaign_report(ledger: Ledger, campaign_id: int | None = None) -> str:
    campaign = ledger.campaign(campaign_id)
    results = list(ledger.rollouts(campaign.id))
    rule = rule_of(campaign)
    summary = campaign.summary or {}
    n_used = summary.get("trials") or len(results)
    used = [r for r in results if r.index < n_used]
    y = [int(r.safe) for r in used]
    s = sum(y)
    decision = campaign.decision or "continue"
    post = rule.prior.update(s, len(used))
    q = post.approval_probability(rule.p0)
    seq = run_sequential(rule, y)
    name = campaign.controller_name
    parts = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>clearance report — {e(name)}</title><style>{CSS}</style></head><body>"]
    parts.append(f"<h1>Deployment validation of <code>{e(name)}</code></h1>")
    status = campaign.status
    parts.append(f"<div class='banner {e(decision)}'>{e(decision.upper())} — q = P(p ≥ {rule.p0:g} | evidence) = "
                 f"{q:.4f}, false-approval risk {post.false_approval_risk(rule.p0):.4g} "
                 f"<span style='font-weight:400'>(campaign {campaign.id}, {e(campaign.mode)}, status {e(status)})"
                 f"</span></div>")

    # Evidence
    ci = post.credible_interval(0.95)
    evidence: list[dict[str, Any]] = [
        {"quantity": "rollouts used n", "value": len(used)}, {"quantity": "safe S", "value": s},
        {"quantity": "unsafe F", "value": len(used) - s},
        {"quantity": "empirical success p̂", "value": (s / len(used)) if used else None},
        {"quantity": "prior", "value": f"Beta({rule.prior.alpha:g}, {rule.prior.beta:g})"},
        {"quantity": "posterior", "value": f"Beta({post.alpha:g}, {post.beta:g})"},
        {"quantity": "95 % credible interval", "value": f"[{ci[0]:.4f}, {ci[1]:.4f}]"},
        {"quantity": "p0, τ_A, τ_R", "value": f"{rule.p0:g}, {rule.tau_accept:g}, {rule.tau_reject:g}"},
        {"quantity": "N_min, N_max", "value": f"{rule.min_rollouts}, {rule.max_rollouts}"},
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
    parts.append("<h2>Evidence</h2>" + _table(evidence))

    # Trajectory and posterior
    n = [st.n for st in seq.trajectory]
    qs = [st.statistic for st in seq.trajectory]
    traj = figures.approval_trajectories({name: (n, qs)}, rule) if n else None
    dens = figures.posterior_density(post.alpha, post.beta, rule.p0, prior=(rule.prior.alpha, rule.prior.beta))
    parts.append("<h2>Approval probability and posterior</h2><div class='grid'>")
    if traj is not None:
        parts.append(_img(figures.to_png_bytes(traj), "approval probability trajectory"))
    parts.append(_img(figures.to_png_bytes(dens), "posterior density") + "</div>")

    # Predictive probability
    if len(used) < rule.max_rollouts and decision == "continue" and len(used) > 0:
        pp = predictive_probability(rule, s, len(used))
        parts.append("<h2>If validation continues to N_max</h2>")
        parts.append(_img(figures.to_png_bytes(figures.predictive_bars(pp.approve, pp.reject, pp.undecided)),
                          "predictive probability"))
        parts.append(f"<p class='note'>Expected additional rollouts: {pp.expected_additional_rollouts:.1f}.</p>")
    else:
        parts.append(f"<h2>If validation continues to N_max</h2><p class='note'>Nothing left to predict: the campaign "
                     f"{'decided' if decision != 'continue' else 'reached N_max'} at n = {len(used)}.</p>")

    # Constraints and end reasons
    cons = list(used[0].flags) if used else []
    rows: list[dict[str, Any]] = [{"constraint": c, "pass rate": np.mean([r.flags.get(c, False) for r in used]),
             "failures": sum(not r.flags.get(c, False) for r in used)} for c in cons]
    spec_text = {c.get("name"): c for c in campaign.spec.get("constraints", [])}
    for r in rows:
        d = spec_text.get(r["constraint"], {})
        r["requirement"] = ", ".join(f"{k} {v}" for k, v in d.items() if k != "name")
    if used and cons:
        marg = float(np.prod([r["pass rate"] for r in rows]))
        joint = s / len(used)
        rows.append({"constraint": "all (joint safe)", "pass rate": joint, "failures": len(used) - s,
                     "requirement": f"product of marginals would be {marg:.4f}"})
    parts.append("<h2>Per-constraint breakdown</h2>" + _table(rows, ["constraint", "requirement", "pass rate", "failures"]))
    ends = Counter(r.end_reason for r in used)
    parts.append("<h2>End reasons</h2>" + _table([{"end reason": k, "rollouts": v} for k, v in sorted(ends.items())]))

    # Reward vs safety and conditional capability
    parts.append("<h2>Reward is not safety</h2><div class='grid'>")
    parts.append(_img(figures.to_png_bytes(figures.reward_vs_safety({name: [r.reward for r in used]},
                                                                      {name: [r.safe for r in used]})),
                      "reward vs safety"))
    numeric = _numeric_conditions(used)
    if numeric:
        panels = {k: binned_capability(np.array(v), np.array(y, dtype=bool), 4, rule.p0) for k, v in numeric.items()}
        parts.append(_img(figures.to_png_bytes(figures.conditional_capability(panels, rule.p0)),
                          "conditional capability"))
    parts.append("</div>")

    # Failed rollouts
    failed = [r for r in used if not r.safe]
    shown = failed[:MAX_FAILED_ROWS]
    frows = [{"index": r.index, "seed": r.seed, "end reason": r.end_reason, "reward": r.reward,
              "failed constraints": ", ".join(k for k, v in r.flags.items() if not v), "error": r.error or ""}
             for r in shown]
    more = (f"<p class='note'>… and {len(failed) - len(shown)} more (all of them: <code>clearance ledger LEDGER "
            f"--campaign {campaign.id} --export failed.csv</code>).</p>") if len(failed) > len(shown) else ""
    parts.append(f"<h2>Failed rollouts ({len(failed)})</h2>" + _table(frows) + more +
                 "<p class='note'>Replay any of them with <code>clearance replay LEDGER --index I --out r.gif</code>.</p>")
    parts.append("<h2>Condition distribution</h2><pre>" + e(json.dumps(campaign.conditions, indent=1)) + "</pre>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _numeric_conditions(results: list[RolloutResult], limit: int = 4) -> dict[str, list[float]]:
    """The varying numeric operating parameters (the ones p(ζ) can be studied along)."""
    if not results:
        return {}
    keys = [k for k, v in results[0].conditions.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    out = {}
    preferred = ["wind_power", "turbulence_power", "main_engine_gain", "gravity", "side_engine_gain"]
    for k in sorted(keys, key=lambda k: (preferred.index(k) if k in preferred else 99, k)):
        vals = [float(r.conditions[k]) for r in results]
        if max(vals) > min(vals):
            out[k] = vals
        if len(out) == limit:
            break
    return out


def write_report(ledger_path: str | Path, out: str | Path, campaign_id: int | None = None) -> Path:
    out = Path(out)
    with Ledger(ledger_path, create=False, readonly=True) as ledger:
        text = campaign_report(ledger, campaign_id)
    out.write_text(text, encoding="utf-8")
    return out
