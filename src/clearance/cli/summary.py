"""``validate --summary-md FILE``: a Markdown verdict for a CI job summary.

Appended (``$GITHUB_STEP_SUMMARY`` is appended to, and nothing a user wrote is lost):
the decision in capitals, n, S, q and the false-approval risk, a per-constraint table,
and the commands that show more.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from clearance.cli.common import fmt_prob, is_ledger
from clearance.errors import InvalidInputError, RuntimeFailure, expected

if TYPE_CHECKING:
    from clearance.api import Verdict


def check_summary_target(path: Path) -> None:
    """Refuse before any work a target that cannot be appended to (or is a ledger)."""
    if path.is_dir():
        raise InvalidInputError(expected("a --summary-md file path", f"{path} (a directory)"))
    if not path.parent.exists():
        raise InvalidInputError(expected("a --summary-md path in an existing directory", str(path)))
    if path.exists() and is_ledger(path):
        raise InvalidInputError(expected("a --summary-md path that is not a ledger", str(path)))


def summary_markdown(verdict: Verdict) -> str:
    from clearance.stats.rules import rule_from_description

    p = verdict.result
    if p is None:
        raise InvalidInputError(expected("the verdict of a campaign", "one without its result"))
    thresholds = rule_from_description(p.rule).thresholds_text()  # type: ignore[attr-defined]
    decision = "INCONCLUSIVE (continue)" if p.inconclusive else p.decision.upper()
    lines = [
        f"### clearance: {decision} — {p.controller['name']}",
        "",
        f"{p.domain} under `{p.conditions}`, spec `{p.spec}`, {p.mode} rule "
        f"p0 = {p.p0:g}, {thresholds}, seed {p.master_seed}.",
        "",
        "| n | S | F | q = P(p ≥ p0) | false-approval risk | stopping time |",
        "|---|---|---|---|---|---|",
        f"| {p.trials} | {p.successes} | {p.failures} | {fmt_prob(p.approval_probability, p.false_approval_risk)} | "
        f"{fmt_prob(p.false_approval_risk, p.approval_probability)} | {p.stopping_time} |",
        "",
        "| constraint | pass rate |",
        "|---|---|",
    ]
    for name, rate in p.constraint_pass_rates.items():
        lines.append(f"| {name} | {'—' if rate is None else f'{rate:.3f}'} |")
    lines += _deployment_lines(verdict)
    if p.ledger:
        lines += ["", f"Evidence: `{p.ledger}` (campaign {p.campaign_id}). "
                  f"`clearance report {p.ledger} --out report.html` shows where failures happen; "
                  f"`clearance audit {p.ledger}` re-simulates rows bitwise."]
    return "\n".join(lines) + "\n\n"


def _deployment_lines(verdict: Verdict) -> list[str]:
    """With real outcomes or regimes the exit code is their decision: the summary says it first-hand."""
    r, g = verdict.real, verdict.regimes
    if r is not None:
        return ["", f"**Deployment decision: {r.decision.upper()}** on the real system: {r.real_successes} of "
                    f"{r.real_trials} real trials safe, q_real = {fmt_prob(r.approval_probability)} "
                    f"(the simulation discounted to {r.effective_sim_trials:.1f} real trials)."]
    if g is not None:
        rows = [f"| {label} | {s} / {n} | {fmt_prob(fit)} |"
                for label, s, n, fit in zip(g.labels, g.successes, g.trials, g.fit)]
        return ["", f"**Deployment decision: {g.decision.upper()}** in every regime of `{g.parameter}`: "
                    f"P(fit in every regime) = {fmt_prob(g.all_fit)}; the regime that blocks approval: {g.blocking}.",
                "", "| regime | S / n | P(p ≥ p0) |", "|---|---|---|", *rows]
    return []


def append_summary_markdown(path: Path, verdict: Verdict) -> None:
    try:
        with open(path, "a", encoding="utf-8") as fh:
            fh.write(summary_markdown(verdict))
    except OSError as exc:
        raise RuntimeFailure(expected(f"a writable --summary-md {path}", exc.__class__.__name__)) from None
