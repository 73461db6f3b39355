"""``clearance design``: the fewest rollouts that guarantee a false-approval rate."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clearance import __version__
from clearance.errors import EXIT_CONTINUE
from clearance.cli.common import (
    check_new_output,
    float_arg,
    int_arg,
    add_json_option,
    console,
    emit,
    escape,
    fmt_prob,
)

if TYPE_CHECKING:
    from clearance.stats import DesignRequirements


def cmd_design(args: argparse.Namespace) -> int:
    from clearance.rulefile import rule_file_text, write_rule_file
    from clearance.stats import BayesianRule, BetaPrior, operating_characteristics
    from clearance.stats.design import DesignRequirements, design_rule

    if args.out is not None:
        check_new_output(Path(args.out), args.force, "rule file")  # before the search, not after
    req = DesignRequirements(p0=args.p0, alpha=args.alpha, p1=args.p1, power=args.power,
                             max_budget=args.max_budget, objective=args.objective,
                             prior=BetaPrior(args.prior_alpha, args.prior_beta), search_prior=args.search_prior)
    result = design_rule(req)
    d = result.design
    rule = d.rule
    grid = sorted({req.p0 - 0.02, req.p0 - 0.01, req.p0, (req.p0 + req.p1) / 2, req.p1, min(req.p1 + 0.005, 0.9999)})
    grid = [p for p in grid if 0.0 < p < 1.0]
    paper = BayesianRule(p0=req.p0)
    oc, paper_oc = operating_characteristics(rule, grid), operating_characteristics(paper, [req.p0, req.p1])
    fixed = result.fixed_n
    payload: dict[str, Any] = {
        "feasible": result.feasible,
        "requirements": {"p0": req.p0, "alpha": req.alpha, "p1": req.p1, "power": req.power,
                         "max_budget": req.max_budget, "objective": req.objective},
        "rule": {k: v for k, v in rule.parameters().items() if k != "p0"},
        "false_approval_rate": d.false_approval_rate,
        "power": d.power,
        "expected_rollouts": {"p0": d.expected_rollouts_p0, "p1": d.expected_rollouts_p1},
        "operating_characteristics": [
            {"p": float(p), "approve": float(a), "reject": float(r), "undecided": float(u), "expected_rollouts": float(e)}
            for p, a, r, u, e in zip(oc.p, oc.approve, oc.reject, oc.undecided, oc.expected_rollouts)],
        "paper_rule": {"rule": paper.parameters(), "false_approval_rate": float(paper_oc.approve[0]),
                       "power": float(paper_oc.approve[1]),
                       "expected_rollouts": {"p0": float(paper_oc.expected_rollouts[0]),
                                             "p1": float(paper_oc.expected_rollouts[1])}},
        "fixed_n_equivalent": (None if fixed is None else
                               {"rollouts": fixed.rollouts, "max_failures": fixed.max_failures,
                                "false_approval_rate": fixed.false_approval_rate, "power": fixed.power}),
        "searched": result.searched(),
    }
    if args.out is not None:
        design_record = {"by": f"clearance {__version__} design", **payload["requirements"],
                         "feasible": result.feasible, "false_approval_rate": d.false_approval_rate,
                         "power_achieved": d.power, "expected_rollouts_p0": d.expected_rollouts_p0,
                         "expected_rollouts_p1": d.expected_rollouts_p1}
        comment = (f"Designed by clearance design: false approval ≤ {req.alpha:g} at p0 = {req.p0:g}, "
                   f"power ≥ {req.power:g} at p1 = {req.p1:g}" if result.feasible else
                   "clearance design: no rule in the budget met the requirements; this is the closest one")
        write_rule_file(args.out, rule_file_text(rule, design_record, comment), force=args.force)
        payload["out"] = args.out
    emit(args, payload, lambda: print_design(payload, req))
    return 0 if result.feasible else EXIT_CONTINUE


def print_design(p: dict[str, Any], req: DesignRequirements) -> None:
    from rich.table import Table

    c = console()
    r = p["rule"]
    head = "Design" if p["feasible"] else "[bold yellow]No design in the budget meets the requirements[/]; closest"
    c.print(f"{head}: τ_A = {r['tau_accept']:.6g}, τ_R = {r['tau_reject']:.4g}, N_min = {r['min_rollouts']}, "
            f"N_max = {r['max_rollouts']}, prior Beta({r['prior_alpha']:g}, {r['prior_beta']:g})")
    c.print(f"false-approval rate sup_(p ≤ {req.p0:g}) P(approve | p) = {fmt_prob(p['false_approval_rate'])} "
            f"(required ≤ {req.alpha:g}); power P(approve | {req.p1:g}) = {fmt_prob(p['power'])} "
            f"(required ≥ {req.power:g})")
    t = Table(title="Exact operating characteristics of the design")
    for col in ("p", "P(approve)", "P(reject)", "P(undecided)", "E[N]"):
        t.add_column(col, justify="right")
    for row in p["operating_characteristics"]:
        t.add_row(f"{row['p']:.4f}", fmt_prob(row["approve"]), fmt_prob(row["reject"]), fmt_prob(row["undecided"]),
                  f"{row['expected_rollouts']:.1f}")
    c.print(t)
    cmp = Table(title="Compared")
    for col in ("rule", "false approval", "power", f"E[N | {req.p0:g}]", f"E[N | {req.p1:g}]", "N_max"):
        cmp.add_column(col, justify="right")
    e = p["expected_rollouts"]
    cmp.add_row("this design", fmt_prob(p["false_approval_rate"]), fmt_prob(p["power"]), f"{e['p0']:.1f}",
                f"{e['p1']:.1f}", str(r["max_rollouts"]))
    pr = p["paper_rule"]
    cmp.add_row("paper's rule", fmt_prob(pr["false_approval_rate"]), fmt_prob(pr["power"]),
                f"{pr['expected_rollouts']['p0']:.1f}", f"{pr['expected_rollouts']['p1']:.1f}",
                str(pr["rule"]["max_rollouts"]))
    f = p["fixed_n_equivalent"]
    if f is not None:
        cmp.add_row(f"fixed N = {f['rollouts']}, ≤ {f['max_failures']} fail", fmt_prob(f["false_approval_rate"]),
                    fmt_prob(f["power"]), str(f["rollouts"]), str(f["rollouts"]), str(f["rollouts"]))
    c.print(cmp)
    sr = p["searched"]
    c.print(f"searched {sr['candidate_rules']:,} rules ({sr['distinct_lattices']:,} distinct lattices) "
            f"in {sr['seconds']:.1f} s" + (f"; written to {escape(p['out'])}" if "out" in p else ""))


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("design", help="the fewest rollouts that guarantee a false-approval rate (exact search)")
    p.add_argument("--p0", type=float_arg, default=0.95, help="required capability p0 (default 0.95)")
    p.add_argument("--alpha", type=float_arg, default=0.05,
                   help="guarantee sup_(p ≤ p0) P(approve | p) ≤ alpha (default 0.05)")
    p.add_argument("--p1", type=float_arg, default=0.99, help="a capability that should be approved (default 0.99)")
    p.add_argument("--power", type=float_arg, default=0.8, help="P(approve | p1) ≥ power (default 0.8)")
    p.add_argument("--max-budget", type=int_arg, default=1000, help="largest N_max searched (default 1000)")
    p.add_argument("--objective", choices=["en-p1", "en-p0", "max-n"], default="en-p1",
                   help="minimise E[N | p1] (default), E[N | p0] or N_max")
    p.add_argument("--prior-alpha", type=float_arg, default=1.0, help="Beta prior α0 (default 1)")
    p.add_argument("--prior-beta", type=float_arg, default=1.0, help="Beta prior β0 (default 1)")
    p.add_argument("--search-prior", action="store_true",
                   help="also search the prior among Beta(1,1), Beta(.5,.5), Beta(2,1), Beta(1,2)")
    p.add_argument("--out", help="write the rule to this TOML file (use it with --rule-file)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    add_json_option(p)
    p.set_defaults(func=cmd_design)
