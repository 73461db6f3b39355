"""The report of a search campaign (``falsify``, ``estimate``, ``sensitivity``): what it found,
labelled as what it is — no approval evidence, since its conditions were chosen, not drawn from G."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from clearance.evidence.campaigns import Campaign
from clearance.evidence.ledger import Ledger
from clearance.evidence.matching import find_beside
from clearance.report import figures
from clearance.report.html_parts import CSS, e, png_img, rows_table

TITLES = {"falsify": "Falsification search", "estimate": "Failure-probability estimate",
          "sensitivity": "What drives failures (Sobol' indices)"}


def search_report(ledger: Ledger, campaign: Campaign) -> str:
    s = campaign.summary or {}
    name = campaign.controller_name
    parts = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>clearance {e(campaign.mode)} — "
             f"{e(name)}</title><style>{CSS}</style></head><body>",
             f"<h1>{TITLES[campaign.mode]} of <code>{e(name)}</code></h1>",
             f"<div class='banner continue'><b>Not approval evidence.</b> The operating conditions of these "
             f"{ledger.count(campaign.id)} rollouts were chosen by a search over the support of "
             f"<code>{e(campaign.conditions.get('name'))}</code>, not drawn from it; <code>clearance validate</code> "
             f"decides deployment. Campaign {campaign.id}, status {e(campaign.status)}, seed {campaign.master_seed}."
             "</div>"]
    if campaign.mode == "falsify":
        parts.append(_falsify(s, lambda index: replay_command(ledger, campaign, index)))
    elif campaign.mode == "estimate":
        parts.append(_estimate(s))
    else:
        parts.append(_sensitivity(s))
    parts.append("</body></html>")
    return "\n".join(parts)


def replay_command(ledger: Ledger, campaign: Campaign, index: int) -> str:
    """The command that re-runs rollout ``index`` of this campaign from its seed."""
    return f"clearance replay {ledger.path} --campaign {campaign.id} --index {index} --out rollout-{index}.gif"


def _falsify(s: dict[str, Any], replay: Callable[[int], str]) -> str:
    out = [f"<p>{s.get('failures', 0)} failures in {s.get('rollouts', 0)} rollouts ({e(s.get('method'))}): "
           f"{s.get('failures_per_1000', 0.0):.1f} per 1,000.</p>"]
    progress = s.get("progress") or []
    if progress:
        ax = figures.search_progress([p["rollouts"] for p in progress], [p["failures"] for p in progress])
        out.append(png_img(figures.to_png_bytes(ax), "failures found against rollouts"))
    rows = [{"mode": k, "violated most": m["constraint"], "count": m["count"],
             "also failed": ", ".join(f"{c} {v}" for c, v in m["failed_constraints"].items() if c != m["constraint"]),
             "most likely member": m["most_likely_member"], "replay": replay(m["most_likely_member"])}
            for k, m in enumerate(s.get("modes") or [], 1)]
    out.append("<h2>Failure modes</h2>" + (rows_table(rows) if rows else "<p>None found.</p>"))
    for k, m in enumerate((s.get("modes") or [])[:5], 1):
        out.append(f"<h3>Mode {k}: its most likely member under G (rollout {m['most_likely_member']})</h3>" +
                   rows_table([{"parameter": p, "value": v} for p, v in m["conditions"].items()]))
    stress = s.get("stress_conditions")
    if stress:
        out.append("<h2>Stress conditions (the failure region found)</h2>" +
                   rows_table([{"parameter": p, "law": str(v)} for p, v in stress["parameters"].items()]))
    return "".join(out)


def _estimate(s: dict[str, Any]) -> str:
    if s.get("estimate") is None:
        return f"<p><b>No estimate</b>: {e(s.get('note'))}</p>"
    lo, hi = s["confidence_interval"]
    rows = [{"P(fail)": s["estimate"], "interval": f"[{lo:.4g}, {hi:.4g}]", "relative standard error":
             s["relative_standard_error"], "rollouts": s["rollouts"], "failures": s["failures"],
             "effective failures": s["effective_failures"], "plain rollouts for this error":
             s["plain_rollouts_for_same_error"], "gain": s["gain"]}]
    note = f"<p class='note'>{e(s['note'])}</p>" if s.get("note") else ""
    return "<h2>Estimate</h2>" + rows_table(rows) + note + "<h2>Stages</h2>" + rows_table(s.get("stages") or [])


def sensitivity_beside(ledger: Ledger, campaign: Campaign) -> str:
    """In a validation campaign's report: the Sobol' indices of the newest ``clearance
    sensitivity`` campaign of the same controller, G and spec in the ledger, if there is one."""
    c = find_beside(ledger, "sensitivity", campaign)
    if c is None:
        return ("<p class='note'>What drives failures globally (Sobol' indices): <code>clearance sensitivity</code> "
                "with this ledger adds them here.</p>")
    return (f"<h3>What drives failures: Sobol' indices (campaign {c.id}, {ledger.count(c.id)} rollouts of a "
            f"sensitivity design, not evidence)</h3>" + _sensitivity(c.summary or {}))


def _sensitivity(s: dict[str, Any]) -> str:
    out = [f"<p class='note'>{e(s['reading'])}.</p>"] if s.get("reading") else []
    for output in ("margin", "failure"):
        o = (s.get("outputs") or {}).get(output) or {}
        out.append(f"<h2>Indices of the {'safety margin' if output == 'margin' else 'failure indicator'}</h2>")
        if o.get("note"):
            out.append(f"<p class='note'>{e(o['note'])}</p>")
            continue
        out.append(rows_table([{"parameter": r["parameter"], "first": r["first"], "first interval":
                            f"[{r['first_interval'][0]:.3f}, {r['first_interval'][1]:.3f}]", "total": r["total"],
                            "total interval": f"[{r['total_interval'][0]:.3f}, {r['total_interval'][1]:.3f}]"}
                           for r in o.get("indices") or []]))
    return "".join(out)
