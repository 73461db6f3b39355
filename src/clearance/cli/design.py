"""``clearance design``: the fewest rollouts that guarantee a false-approval rate.

Three families: ``bayes`` (the paper's rule, τ_A, τ_R, N_min, N_max searched), ``optimal``
(the best boundary table any test can be, with the randomized optimum as its lower bound)
and ``sprt`` (Wald's test truncated, a comparator). Each prints the same comparison and
what the budget can separate at all.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clearance import __version__
from clearance.cli.common import (
    add_json_option,
    check_new_output,
    console,
    emit,
    escape,
    float_arg,
    fmt_prob,
    int_arg,
)
from clearance.errors import EXIT_CONTINUE, InvalidInputError, expected

if TYPE_CHECKING:
    from clearance.stats import DecisionRule, DesignRequirements

FAMILIES = ("bayes", "optimal", "sprt", "bayes-risk")
#: --minimize → the Bayesian search's objective.
MINIMIZE_OBJECTIVE = {"p1": "en-p1", "p0": "en-p0", "both": "en-mean"}


@dataclass
class _Designed:
    """What every family returns: the rule, its exact OC at p0 and p1, and family facts."""

    rule: DecisionRule
    feasible: bool
    false_approval_rate: float
    power: float
    expected_rollouts: dict[str, float]
    searched: dict[str, Any]
    extra: dict[str, Any]


def cmd_design(args: argparse.Namespace) -> int:
    from clearance.rulefile import rule_file_text, write_rule_file
    from clearance.stats import BetaPrior
    from clearance.stats.design import DesignRequirements

    if args.out is not None:
        check_new_output(Path(args.out), args.force, "rule file")  # before the search, not after
    objective = _objective(args)
    req = DesignRequirements(p0=args.p0, alpha=args.alpha, p1=args.p1, power=args.power,
                             max_budget=args.max_budget, objective=objective,
                             prior=BetaPrior(args.prior_alpha, args.prior_beta), search_prior=args.search_prior)
    if args.family != "bayes" and args.search_prior:
        raise InvalidInputError(expected("--search-prior with --family bayes only", f"--family {args.family}"))
    if args.family == "bayes-risk" and args.search_prior:
        raise InvalidInputError(expected("--search-prior with --family bayes only", "--family bayes-risk"))
    designed = {"bayes": _bayes, "optimal": _optimal, "sprt": _sprt, "bayes-risk": _bayes_risk}[args.family](req, args)
    payload = _payload(args, req, designed)
    if args.out is not None:
        write_rule_file(args.out, rule_file_text(designed.rule, _design_record(payload), _comment(payload, req)),
                        force=args.force)
        payload["out"] = args.out
    emit(args, payload, lambda: print_design(payload, req))
    return 0 if designed.feasible else EXIT_CONTINUE


def _objective(args: argparse.Namespace) -> str:
    if args.objective is not None and args.minimize is not None:
        raise InvalidInputError(expected("either --objective or --minimize", "both"))
    if args.objective is not None:
        if args.family == "optimal" and args.objective not in ("en-p1", "en-p0"):
            raise InvalidInputError(expected("--minimize p1|p0|both with --family optimal", args.objective))
        return str(args.objective)
    return MINIMIZE_OBJECTIVE[args.minimize or "p1"]


def _bayes(req: DesignRequirements, args: argparse.Namespace) -> _Designed:
    from clearance.stats.design import design_rule

    result = design_rule(req)
    d = result.design
    return _Designed(d.rule, result.feasible, d.false_approval_rate, d.power,
                     {"p0": d.expected_rollouts_p0, "p1": d.expected_rollouts_p1}, result.searched(), {})


def _optimal(req: DesignRequirements, args: argparse.Namespace) -> _Designed:
    import math

    from clearance.stats.optimal import optimal_test

    minimize = {"en-p1": "p1", "en-p0": "p0", "en-mean": "both"}[req.objective]
    d = optimal_test(req.p0, req.alpha, req.p1, req.power, req.max_budget, minimize, req.prior)
    bound = d.lower_bound if math.isfinite(d.lower_bound) else None
    extra = {"minimize": minimize, "lower_bound": bound,
             "above_lower_bound": None if math.isnan(d.gap) else d.gap, "horizon": req.max_budget}
    return _Designed(d.rule, d.feasible, d.false_approval_rate, d.power,
                     {"p0": d.expected_rollouts_p0, "p1": d.expected_rollouts_p1},
                     {"dual_evaluations": d.planes, "seconds": round(d.seconds, 3)}, extra)


def _sprt(req: DesignRequirements, args: argparse.Namespace) -> _Designed:
    import time

    from clearance.stats.design import design_sprt

    t0 = time.perf_counter()
    d = design_sprt(req)
    return _Designed(d.rule, d.meets(req), d.false_approval_rate, d.power,
                     {"p0": d.expected_rollouts_p0, "p1": d.expected_rollouts_p1},
                     {"truncations": req.max_budget, "seconds": round(time.perf_counter() - t0, 3)}, {})


def _bayes_risk(req: DesignRequirements, args: argparse.Namespace) -> _Designed:
    """The Bayes-optimal rule at the given costs (``stats/bayes_risk.py``), and beside it the
    expected loss of the paper's rule and of the optimal test at the same costs, exactly."""
    import time

    from clearance.stats import BayesianRule, operating_characteristics, optimal_test
    from clearance.stats.bayes_risk import Costs, bayes_risk_rule, expected_loss

    if args.loss_approve is None or args.loss_reject is None or args.cost_per_rollout is None:
        raise InvalidInputError(expected("--cost-per-rollout, --loss-approve and --loss-reject with --family bayes-risk",
                                         "not all three"))
    t0 = time.perf_counter()
    costs = Costs(args.cost_per_rollout, args.loss_approve, args.loss_reject, p0=req.p0, prior=req.prior)
    d = bayes_risk_rule(costs, req.max_budget)
    oc = operating_characteristics(d.rule, [req.p0, req.p1])
    optimal = optimal_test(req.p0, req.alpha, req.p1, req.power, req.max_budget, prior=req.prior).rule
    compared = {"bayes-risk (this design)": d.expected_loss,
                "paper's rule": expected_loss(BayesianRule(p0=req.p0, prior=req.prior), costs),
                f"optimal test (α {req.alpha:g}, p1 {req.p1:g}, power {req.power:g})": expected_loss(optimal, costs),
                "approve without rollouts": d.loss_without_rollouts[0],
                "reject without rollouts": d.loss_without_rollouts[1]}
    extra = {"costs": {"per_rollout": costs.per_rollout, "false_approval": costs.false_approval,
                       "false_rejection": costs.false_rejection},
             "expected_loss": d.expected_loss, "expected_loss_compared": compared}
    return _Designed(d.rule, True, float(oc.approve[0]), float(oc.approve[1]),
                     {"p0": float(oc.expected_rollouts[0]), "p1": float(oc.expected_rollouts[1])},
                     {"states": (req.max_budget + 1) * (req.max_budget + 2) // 2,
                      "seconds": round(time.perf_counter() - t0, 3)}, extra)


def _payload(args: argparse.Namespace, req: DesignRequirements, d: _Designed) -> dict[str, Any]:
    from clearance.stats import operating_characteristics

    grid = sorted({req.p0 - 0.02, req.p0 - 0.01, req.p0, (req.p0 + req.p1) / 2, req.p1, min(req.p1 + 0.005, 0.9999)})
    oc = operating_characteristics(d.rule, [p for p in grid if 0.0 < p < 1.0])
    return {
        "feasible": d.feasible,
        "family": args.family,
        "requirements": {"p0": req.p0, "alpha": req.alpha, "p1": req.p1, "power": req.power,
                         "max_budget": req.max_budget, "objective": req.objective},
        "rule_name": d.rule.name,
        "rule": {k: v for k, v in d.rule.parameters().items() if k != "p0"},
        "false_approval_rate": d.false_approval_rate,
        "power": d.power,
        "expected_rollouts": d.expected_rollouts,
        **d.extra,
        "operating_characteristics": [
            {"p": float(p), "approve": float(a), "reject": float(r), "undecided": float(u), "expected_rollouts": float(e)}
            for p, a, r, u, e in zip(oc.p, oc.approve, oc.reject, oc.undecided, oc.expected_rollouts)],
        **_references(req),
        "searched": d.searched,
    }


def _references(req: DesignRequirements) -> dict[str, Any]:
    """The paper's rule, the smallest fixed-N test and the budget's limit, beside every design."""
    from clearance.stats import BayesianRule, fixed_n_test, operating_characteristics, separation

    paper = BayesianRule(p0=req.p0)
    paper_oc = operating_characteristics(paper, [req.p0, req.p1])
    fixed = fixed_n_test(req.p0, req.alpha, req.p1, req.power, limit=req.max_budget)
    limit = separation(req.p0, req.alpha, req.power, req.max_budget)
    return {
        "paper_rule": {"rule": paper.parameters(), "false_approval_rate": float(paper_oc.approve[0]),
                       "power": float(paper_oc.approve[1]),
                       "expected_rollouts": {"p0": float(paper_oc.expected_rollouts[0]),
                                             "p1": float(paper_oc.expected_rollouts[1])}},
        "fixed_n_equivalent": (None if fixed is None else
                               {"rollouts": fixed.rollouts, "max_failures": fixed.max_failures,
                                "false_approval_rate": fixed.false_approval_rate, "power": fixed.power}),
        # "Can I show p1 with this budget?": no test of ≤ max_budget rollouts separates a smaller p1.
        "separation": {"rollouts": limit.rollouts, "smallest_p1_any_test": limit.p1_any_test,
                       "smallest_p1_fixed_n": limit.p1_fixed_n, "fixed_n_max_failures": limit.max_failures,
                       "rollouts_to_approve_at_all": limit.rollouts_to_approve},
    }


def _design_record(p: dict[str, Any]) -> dict[str, Any]:
    record = {"by": f"clearance {__version__} design", "family": p["family"], **p["requirements"],
              "feasible": p["feasible"], "false_approval_rate": p["false_approval_rate"],
              "power_achieved": p["power"], "expected_rollouts_p0": p["expected_rollouts"]["p0"],
              "expected_rollouts_p1": p["expected_rollouts"]["p1"]}
    if p.get("lower_bound") is not None:
        record["lower_bound"] = p["lower_bound"]
        record["minimize"] = p["minimize"]
    if "costs" in p:
        record.update({f"cost_{k}": v for k, v in p["costs"].items()}, expected_loss=p["expected_loss"])
    return record


def _comment(p: dict[str, Any], req: DesignRequirements) -> str:
    if "costs" in p:
        c = p["costs"]
        return (f"Designed by clearance design --family bayes-risk: the least expected loss at c = {c['per_rollout']:g} "
                f"a rollout, L_A = {c['false_approval']:g}, L_R = {c['false_rejection']:g}, p0 = {req.p0:g}")
    if not p["feasible"]:
        return "clearance design: no rule in the budget met the requirements; this is the closest one"
    return (f"Designed by clearance design --family {p['family']}: false approval ≤ {req.alpha:g} at "
            f"p0 = {req.p0:g}, power ≥ {req.power:g} at p1 = {req.p1:g}")


def print_design(p: dict[str, Any], req: DesignRequirements) -> None:
    c = console()
    head = "Design" if p["feasible"] else "[bold yellow]No design in the budget meets the requirements[/]; closest"
    c.print(f"{head} ({p['family']}): {escape(_rule_line(p))}")
    if "costs" in p:
        _print_losses(p, req)
    required = ("", "") if "costs" in p else (f" (required ≤ {req.alpha:g})", f" (required ≥ {req.power:g})")
    c.print(f"false-approval rate sup_(p ≤ {req.p0:g}) P(approve | p) = {fmt_prob(p['false_approval_rate'])}"
            f"{required[0]}; power P(approve | {req.p1:g}) = {fmt_prob(p['power'])}{required[1]}"
            + (" — what the costs give, not requirements" if "costs" in p else ""))
    e = p["expected_rollouts"]
    c.print(f"E[N | {req.p0:g}] = {e['p0']:.2f}, E[N | {req.p1:g}] = {e['p1']:.2f}")
    if p.get("lower_bound") is not None:
        gap = p["above_lower_bound"]
        minimized = {"p1": f"E[N | {req.p1:g}]", "p0": f"E[N | {req.p0:g}]", "both": "the mean of the two"}
        c.print(f"no test with N_max ≤ {p['horizon']} (randomized ones included) has {minimized[p['minimize']]} "
                f"below {p['lower_bound']:.2f}" + ("" if gap is None else f"; this table is {gap:.2%} above it"))
    if p["rule_name"] == "boundary":
        _print_table(p)
    _print_oc(p)
    _print_comparison(p, req)
    _print_separation(p, req)
    sr = p["searched"]
    c.print(f"searched in {sr['seconds']:.1f} s" + (f"; written to {escape(p['out'])}" if "out" in p else ""))


def _print_losses(p: dict[str, Any], req: DesignRequirements) -> None:
    from rich.table import Table

    c = p["costs"]
    t = Table(title=f"Expected loss E\\[c·N + L_A·1(false approval) + L_R·1(false rejection)] under the prior "
                    f"Beta({req.prior.alpha:g}, {req.prior.beta:g}): c = {c['per_rollout']:g}, L_A = "
                    f"{c['false_approval']:g}, L_R = {c['false_rejection']:g} (exact)")
    t.add_column("rule")
    t.add_column("expected loss", justify="right")
    for name, loss in p["expected_loss_compared"].items():
        t.add_row(escape(name), f"{loss:.6g}")
    console().print(t)


def _rule_line(p: dict[str, Any]) -> str:
    from clearance.stats.rules import rule_from_description

    rule = rule_from_description({**p["rule"], "rule": p["rule_name"], "p0": p["requirements"]["p0"]})
    text = getattr(rule, "thresholds_text", None)
    line = text() if text is not None else repr(rule)
    if rule.name == "bayes":
        line += f", prior Beta({p['rule']['prior_alpha']:g}, {p['rule']['prior_beta']:g})"
    return line


def _print_table(p: dict[str, Any]) -> None:
    """The boundary table where it changes: n, a(n), r(n) (approve F ≤ a, reject F ≥ r)."""
    from rich.table import Table

    a, r = p["rule"]["approve_max_failures"], p["rule"]["reject_min_failures"]
    t = Table(title="Boundary table (rows where a(n) or r(n) changes; − : no decision that way at n)")
    for col in ("n", "approve if F ≤ a(n)", "reject if F ≥ r(n)"):
        t.add_column(col, justify="right")
    last = None
    for n, (an, rn) in enumerate(zip(a, r), start=1):
        shown = ("−" if an < 0 else str(an), "−" if rn > n else str(rn))
        if shown != last or n == len(a):
            t.add_row(str(n), *shown)
            last = shown
    console().print(t)


def _print_oc(p: dict[str, Any]) -> None:
    from rich.table import Table

    t = Table(title="Exact operating characteristics of the design")
    for col in ("p", "P(approve)", "P(reject)", "P(undecided)", "E[N]"):
        t.add_column(col, justify="right")
    for row in p["operating_characteristics"]:
        t.add_row(f"{row['p']:.4f}", fmt_prob(row["approve"]), fmt_prob(row["reject"]), fmt_prob(row["undecided"]),
                  f"{row['expected_rollouts']:.1f}")
    console().print(t)


def _print_comparison(p: dict[str, Any], req: DesignRequirements) -> None:
    from rich.table import Table

    t = Table(title="Compared")
    for col in ("rule", "false approval", "power", f"E[N | {req.p0:g}]", f"E[N | {req.p1:g}]", "N_max"):
        t.add_column(col, justify="right")
    e = p["expected_rollouts"]
    t.add_row(f"this design ({p['family']})", fmt_prob(p["false_approval_rate"]), fmt_prob(p["power"]),
              f"{e['p0']:.1f}", f"{e['p1']:.1f}", str(p["rule"]["max_rollouts"]))
    if p.get("lower_bound") is not None:
        bound = f"{p['lower_bound']:.1f}"
        t.add_row("limit: best randomized test", f"≤ {req.alpha:g}", f"≥ {req.power:g}",
                  bound if p["minimize"] == "p0" else "", bound if p["minimize"] == "p1" else "", str(p["horizon"]))
    pr = p["paper_rule"]
    t.add_row("paper's rule", fmt_prob(pr["false_approval_rate"]), fmt_prob(pr["power"]),
              f"{pr['expected_rollouts']['p0']:.1f}", f"{pr['expected_rollouts']['p1']:.1f}",
              str(pr["rule"]["max_rollouts"]))
    f = p["fixed_n_equivalent"]
    if f is not None:
        t.add_row(f"fixed N = {f['rollouts']}, ≤ {f['max_failures']} fail", fmt_prob(f["false_approval_rate"]),
                  fmt_prob(f["power"]), str(f["rollouts"]), str(f["rollouts"]), str(f["rollouts"]))
    console().print(t)


def _print_separation(p: dict[str, Any], req: DesignRequirements) -> None:
    s = p["separation"]
    c = console()
    if s["smallest_p1_any_test"] is None:
        c.print(f"With {s['rollouts']:,} rollouts no test shows p ≥ {req.p0:g} at α = {req.alpha:g} with power "
                f"{req.power:g} at any p1 < 1: approving at all takes ≥ {s['rollouts_to_approve_at_all']:,} "
                f"rollouts (every one safe).")
        return
    c.print(f"With {s['rollouts']:,} rollouts, the smallest p1 any test separates from p0 = {req.p0:g} "
            f"(α {req.alpha:g}, power {req.power:g}) is {s['smallest_p1_any_test']:.5f} "
            f"(fixed N = {s['rollouts']}, ≤ {s['fixed_n_max_failures']} fail: {s['smallest_p1_fixed_n']:.5f}).")


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("design", help="the fewest rollouts that guarantee a false-approval rate (exact search)")
    p.add_argument("--family", choices=FAMILIES, default="bayes",
                   help="bayes: the paper's rule (τ_A, τ_R, N_min, N_max searched); optimal: the boundary table "
                        "that minimises E[N] over all tests, with its lower bound; sprt: Wald's test truncated; "
                        "bayes-risk: the rule of least expected loss at the costs below (backward induction, exact)")
    p.add_argument("--cost-per-rollout", type=float_arg, default=None, metavar="C",
                   help="bayes-risk: what one rollout costs, in the units of the losses")
    p.add_argument("--loss-approve", type=float_arg, default=None, metavar="L_A",
                   help="bayes-risk: the loss of approving a controller whose p < p0")
    p.add_argument("--loss-reject", type=float_arg, default=None, metavar="L_R",
                   help="bayes-risk: the loss of rejecting a controller whose p ≥ p0")
    p.add_argument("--p0", type=float_arg, default=0.95, help="required capability p0 (default 0.95)")
    p.add_argument("--alpha", type=float_arg, default=0.05,
                   help="guarantee sup_(p ≤ p0) P(approve | p) ≤ alpha (default 0.05)")
    p.add_argument("--p1", type=float_arg, default=0.99, help="a capability that should be approved (default 0.99)")
    p.add_argument("--power", type=float_arg, default=0.8, help="P(approve | p1) ≥ power (default 0.8)")
    p.add_argument("--max-budget", type=int_arg, default=1000,
                   help="largest N_max searched (the optimal test's horizon; default 1000)")
    p.add_argument("--minimize", choices=list(MINIMIZE_OBJECTIVE),
                   help="minimise E[N | p1] (default), E[N | p0] or their mean")
    p.add_argument("--objective", choices=["en-p1", "en-p0", "en-mean", "max-n"],
                   help="the same as --minimize, in the bayes search's words (max-n: the smallest N_max)")
    p.add_argument("--prior-alpha", type=float_arg, default=1.0, help="Beta prior α0 (default 1)")
    p.add_argument("--prior-beta", type=float_arg, default=1.0, help="Beta prior β0 (default 1)")
    p.add_argument("--search-prior", action="store_true",
                   help="also search the prior among Beta(1,1), Beta(.5,.5), Beta(2,1), Beta(1,2) (bayes)")
    p.add_argument("--out", help="write the rule to this TOML file (use it with --rule-file)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    add_json_option(p)
    p.set_defaults(func=cmd_design)
