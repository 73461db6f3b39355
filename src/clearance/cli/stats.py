"""Commands of the statistics core: posterior, sequential, oc, boundary, predict, plan."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from clearance.cli.common import (
    DECISION_EXIT,
    add_json_option,
    add_rule_options,
    console,
    decision_style,
    emit,
    escape,
    float_arg,
    fmt_prob,
    int_arg,
    parse_outcomes,
    parse_p_grid,
    posterior_rule_from_args,
    read_text_file,
    rule_from_args,
    rule_option,
)

if TYPE_CHECKING:
    from clearance.stats import DecisionRule


def cmd_posterior(args: argparse.Namespace) -> int:
    from clearance.stats._checks import check_counts

    s, n = check_counts(args.successes, args.trials)
    rule = posterior_rule_from_args(args)
    # The posterior judges the evidence as it stands, so more than N_max trials is allowed.
    if n > rule.max_rollouts:
        rule = rule.with_max_rollouts(n)
    post = rule.prior.update(s, n)
    lo, hi = post.credible_interval(0.95)
    decision = rule.decide(s, n).value
    payload: dict[str, Any] = {
        "rule": rule.describe(),
        "successes": s,
        "failures": n - s,
        "trials": n,
        "prior_alpha": post.prior.alpha,
        "prior_beta": post.prior.beta,
        "posterior_alpha": post.alpha,
        "posterior_beta": post.beta,
        "posterior_mean": post.mean,
        "posterior_variance": post.variance,
        "credible_interval": [lo, hi],
        "p0": rule.p0,
        "approval_probability": post.approval_probability(rule.p0),
        "false_approval_risk": post.false_approval_risk(rule.p0),
        "tau_accept": getattr(rule, "tau_accept", None),  # None: a boundary table decides
        "tau_reject": getattr(rule, "tau_reject", None),
        "min_rollouts": rule.min_rollouts,
        "decision": decision,
    }

    def table() -> None:
        from rich.table import Table

        t = Table(title=f"Posterior after {s} safe of {n} rollouts", show_header=False)
        t.add_row("posterior", f"Beta({post.alpha:g}, {post.beta:g})")
        t.add_row("posterior mean", f"{post.mean:.4f}")
        t.add_row("posterior variance", f"{post.variance:.3g}")
        t.add_row("95 % credible interval", f"[{lo:.4f}, {hi:.4f}]")
        q, risk = payload["approval_probability"], payload["false_approval_risk"]
        t.add_row(f"approval probability q = P(p ≥ {rule.p0:g})", fmt_prob(q, risk))
        t.add_row("false-approval risk 1 − q", fmt_prob(risk, q))
        t.add_row("decision", f"[{decision_style(decision)}]{decision.upper()}[/]")
        console().print(t)

    emit(args, payload, table)
    return DECISION_EXIT[decision]


def cmd_sequential(args: argparse.Namespace) -> int:
    from clearance.stats import run_sequential

    if args.outcomes is not None:
        outcomes = parse_outcomes(args.outcomes)
    else:
        outcomes = parse_outcomes(read_text_file(args.outcomes_file, "outcomes file"), "outcomes file")
    rule = posterior_rule_from_args(args)
    result = run_sequential(rule, outcomes)
    decision = result.decision.value
    payload: dict[str, Any] = {
        "decision": decision,
        "stopping_time": result.stopping_time,
        "trials": result.trials,
        "successes": result.successes,
        "failures": result.failures,
        "approval_probability": result.trajectory[-1].statistic,
        "false_approval_risk": rule.prior.update(result.successes, result.trials).false_approval_risk(rule.p0),
        "outcomes_given": len(outcomes),
        "outcomes_ignored": result.outcomes_ignored,
        "rule": rule.describe(),
        "trajectory": [
            {"n": st.n, "successes": st.successes, "approval_probability": st.statistic, "decision": st.decision.value}
            for st in result.trajectory
        ],
    }

    def table() -> None:
        c = console()
        stop = "—" if result.stopping_time is None else str(result.stopping_time)
        c.print(f"[{decision_style(decision)}]{decision.upper()}[/]  stopping time N_π = {stop}, "
                f"S = {result.successes}, F = {result.failures}, q = {fmt_prob(payload['approval_probability'])}")
        if result.outcomes_ignored:
            c.print(f"{result.outcomes_ignored} outcomes after the stopping time were not used.")
        if result.stopping_time is None:
            c.print(f"The outcomes ran out at n = {result.trials} before the rule decided (N_max = {rule.max_rollouts}).")

    emit(args, payload, table)
    return DECISION_EXIT[decision]


def _p_values(args: argparse.Namespace) -> list[float]:
    if args.p_grid is not None:
        return parse_p_grid(args.p_grid)
    return list(args.p)


def false_approval_summary(rule: DecisionRule) -> dict[str, Any]:
    """The frequentist false-approval rate at p0 and at p0 − 0.01, beside the rule's τ_A.

    τ_A bounds the posterior risk when the rule approves, not how often an unfit controller
    is approved; the two are reported side by side so nobody reads one as the other.
    """
    from clearance.stats import operating_characteristics

    p0 = rule.p0
    below = max(p0 - 0.01, 0.0)
    oc = operating_characteristics(rule, [p0, below])
    out: dict[str, Any] = {"p0": p0, "at_p0": float(oc.approve[0]), "at_p0_minus_0.01": float(oc.approve[1])}
    tau = getattr(rule, "tau_accept", None)
    if tau is not None:
        out["tau_accept"] = tau
        out["exceeds_one_minus_tau_accept"] = bool(oc.approve[0] > 1.0 - tau)
    return out


def false_approval_sentence(fa: dict[str, Any]) -> str:
    text = (f"false-approval rate P(approve | p = {fa['p0']:g}) = {fmt_prob(fa['at_p0'])} "
            f"(at p = {fa['p0'] - 0.01:g}: {fmt_prob(fa['at_p0_minus_0.01'])})")
    if fa.get("exceeds_one_minus_tau_accept"):
        text += (f". It exceeds 1 − τ_A = {1 - fa['tau_accept']:.3g}: τ_A bounds the posterior risk at approval, "
                 "not the frequency of approving an unfit controller (clearance design calibrates one).")
    return text


def cmd_oc(args: argparse.Namespace) -> int:
    from clearance.stats import false_approval_rate, operating_characteristics

    rule = rule_from_args(args)
    oc = operating_characteristics(rule, _p_values(args))
    far = false_approval_rate(rule)
    fa = false_approval_summary(rule)
    # Savings are against the common horizon (--max-rollouts), so rules compare on equal terms.
    horizon = rule_option(args, "max_rollouts") if rule.name in ("success-run",) else rule.max_rollouts
    rows = []
    for k, (p, a, r, u, e) in enumerate(zip(oc.p, oc.approve, oc.reject, oc.undecided, oc.expected_rollouts)):
        row: dict[str, Any] = {"p": float(p), "approve": float(a), "reject": float(r), "undecided": float(u),
                               "expected_rollouts": float(e), "saving": 1.0 - float(e) / horizon}
        if args.stopping_time:
            # The law of the stopping time N_π: P(N_π = n) for n = 1 … N_max.
            row["stopping_time_pmf"] = [float(x) for x in oc.stopping_time_pmf[k, 1:]]
        rows.append(row)
    payload: dict[str, Any] = {"rule": rule.describe(), "false_approval_rate": far, "false_approval": fa,
                               "saving_horizon": horizon, "rows": rows}

    def table() -> None:
        from rich.table import Table

        t = Table(title=f"Exact operating characteristics — {escape(repr(rule))}")
        for col in ("p", "P(approve)", "P(reject)", "P(undecided)", "E[N]", "saving"):
            t.add_column(col, justify="right")
        for row in rows:
            t.add_row(f"{row['p']:.4f}", fmt_prob(row["approve"]), fmt_prob(row["reject"]),
                      fmt_prob(row["undecided"]), f"{row['expected_rollouts']:.1f}", f"{row['saving']:.1%}")
        c = console()
        c.print(t)
        c.print(false_approval_sentence(fa))

    emit(args, payload, table)
    return 0


def cmd_boundary(args: argparse.Namespace) -> int:
    from clearance.stats import approval_boundary

    rule = posterior_rule_from_args(args)
    b = approval_boundary(rule, args.trials)
    rows: list[dict[str, Any]] = [
        {"successes": int(s), "approval_probability": float(q), "decision": d.value}
        for s, q, d in zip(b.successes, b.statistic, b.decisions)
    ]
    payload: dict[str, Any] = {
        "trials": b.trials,
        "p0": rule.p0,
        "rule": rule.describe(),
        "min_successes_to_approve": b.min_successes_to_approve,
        "max_successes_to_reject": b.max_successes_to_reject,
        "rows": rows,
    }

    def table() -> None:
        from rich.table import Table

        t = Table(title=f"Approval boundary at n = {b.trials}")
        for col in ("S", "p̂", "q = P(p ≥ p0)", "decision"):
            t.add_column(col, justify="right")
        show = [r for r in rows if r["approval_probability"] >= 1e-6 or r["successes"] == b.trials]
        for r in show:
            t.add_row(str(r["successes"]), f"{r['successes'] / b.trials:.3f}", fmt_prob(r["approval_probability"]),
                      f"[{decision_style(r['decision'])}]{r['decision']}[/]")
        c = console()
        c.print(t)
        if len(show) < len(rows):
            c.print(f"(rows with q < 1e-6 omitted: S ≤ {rows[len(rows) - len(show) - 1]['successes']})")
        c.print(f"smallest S that approves: {b.min_successes_to_approve}; "
                f"largest S that rejects: {b.max_successes_to_reject}")

    emit(args, payload, table)
    return 0


def cmd_predict(args: argparse.Namespace) -> int:
    from clearance.stats import predictive_probability

    rule = posterior_rule_from_args(args)
    pp = predictive_probability(rule, args.successes, args.trials)
    payload: dict[str, Any] = {
        "rule": rule.describe(),
        "successes": args.successes,
        "trials": args.trials,
        "max_rollouts": rule.max_rollouts,
        "current_decision": pp.current_decision.value,
        "already_decided": pp.already_decided,
        "approve": pp.approve,
        "reject": pp.reject,
        "undecided": pp.undecided,
        "expected_additional_rollouts": pp.expected_additional_rollouts,
    }

    def table() -> None:
        c = console()
        if pp.already_decided:
            c.print(f"Already decided at n = {args.trials}: {pp.current_decision.value.upper()}.")
        c.print(f"If validation continues to N_max = {rule.max_rollouts} (posterior predictive):")
        c.print(f"  P(approve)   = {pp.approve:.4f}\n  P(reject)    = {pp.reject:.4f}\n"
                f"  P(undecided) = {pp.undecided:.4f}\n"
                f"  expected additional rollouts = {pp.expected_additional_rollouts:.1f}")

    emit(args, payload, table)
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    from clearance.stats import plan_campaign, smallest_max_rollouts

    rule = posterior_rule_from_args(args)
    plans = [plan_campaign(rule, p) for p in args.assume_p]
    payload: dict[str, Any] = {
        "rule": rule.describe(),
        "rows": [{"p": pl.p, "expected_rollouts": pl.expected_rollouts, "approve": pl.approve,
                  "reject": pl.reject, "undecided": pl.undecided, "saving": pl.saving} for pl in plans],
    }
    if args.target_approval is not None:
        n = smallest_max_rollouts(rule, args.assume_p[0], args.target_approval, limit=args.search_limit)
        payload["target_approval"] = args.target_approval
        payload["target_p"] = args.assume_p[0]
        payload["smallest_max_rollouts"] = n

    def table() -> None:
        from rich.table import Table

        t = Table(title=f"Campaign plan — {rule!r}")
        for col in ("assumed p", "E[N]", "saving", "P(approve)", "P(reject)", "P(undecided)"):
            t.add_column(col, justify="right")
        for r in payload["rows"]:
            t.add_row(f"{r['p']:.4f}", f"{r['expected_rollouts']:.1f}", f"{r['saving']:.1%}",
                      fmt_prob(r["approve"]), fmt_prob(r["reject"]), fmt_prob(r["undecided"]))
        c = console()
        c.print(t)
        if "smallest_max_rollouts" in payload:
            n = payload["smallest_max_rollouts"]
            what = f"N_max = {n}" if n is not None else f"no N_max ≤ {args.search_limit}"
            c.print(f"smallest horizon with P(approve | p = {args.assume_p[0]:g}) ≥ {args.target_approval:g}: {what}")

    emit(args, payload, table)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("posterior", help="posterior, approval probability and decision from counts")
    p.add_argument("--successes", type=int_arg, required=True, help="S: safe rollouts")
    p.add_argument("--trials", type=int_arg, required=True, help="n: rollouts")
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_posterior)

    p = sub.add_parser("sequential", help="run the sequential rule over an ordered outcome string")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--outcomes", help="outcomes in order, e.g. 1101…")
    src.add_argument("--outcomes-file", help="file of 0/1 outcomes (whitespace and commas ignored)")
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_sequential)

    p = sub.add_parser("oc", help="exact operating characteristics of a rule")
    p.add_argument("--rule", choices=["bayes", "empirical", "clopper-pearson", "success-run", "sprt"], default="bayes")
    grid = p.add_mutually_exclusive_group(required=True)
    grid.add_argument("--p", type=float_arg, nargs="+", help="true capabilities p")
    grid.add_argument("--p-grid", help="START:STOP:STEP (STOP included)")
    add_rule_options(p)
    g = p.add_argument_group("comparator rules")
    p.add_argument("--stopping-time", action="store_true", help="include P(N_π = n) for every n in --json rows")
    g.add_argument("--confidence", type=float_arg, default=0.95, help="Clopper–Pearson / success-run confidence")
    g.add_argument("--sprt-p1", type=float_arg, default=0.99, help="SPRT alternative p1 > p0")
    g.add_argument("--sprt-alpha", type=float_arg, default=0.05, help="SPRT α: P(approve | p0)")
    g.add_argument("--sprt-beta", type=float_arg, default=0.10, help="SPRT β: P(reject | p1)")
    add_json_option(p)
    p.set_defaults(func=cmd_oc)

    p = sub.add_parser("boundary", help="approval probability and decision for every S at n trials")
    p.add_argument("--trials", type=int_arg, required=True)
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_boundary)

    p = sub.add_parser("predict", help="probability that continuing to N_max approves / rejects")
    p.add_argument("--successes", type=int_arg, required=True)
    p.add_argument("--trials", type=int_arg, required=True)
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_predict)

    p = sub.add_parser("plan", help="expected rollouts and P(approve) for assumed capabilities")
    p.add_argument("--assume-p", type=float_arg, nargs="+", default=[0.95, 0.97, 0.99], help="assumed true p")
    p.add_argument("--target-approval", type=float_arg, help="find the smallest N_max with P(approve | first p) ≥ this")
    p.add_argument("--search-limit", type=int_arg, default=5000, help="largest N_max searched")
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_plan)
