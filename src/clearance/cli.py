"""The ``clearance`` command-line tool.

Every command prints a readable table, or with ``--json`` one JSON object on stdout.
Errors are one line on stderr ("clearance: expected …, got …") and a documented exit
code, never a traceback:

====  =====================================================
code  meaning
====  =====================================================
0     approve (or success, for commands that do not decide)
1     reject
2     bad input
3     continue / undecided
4     runtime failure
====  =====================================================
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from clearance import __version__
from clearance.errors import (
    EXIT_APPROVE,
    EXIT_BAD_INPUT,
    EXIT_CONTINUE,
    EXIT_REJECT,
    EXIT_RUNTIME_FAILURE,
    ClearanceError,
    InvalidInputError,
    RuntimeFailure,
    expected,
)

DECISION_EXIT = {"approve": EXIT_APPROVE, "reject": EXIT_REJECT, "continue": EXIT_CONTINUE}


class _UsageError(Exception):
    """argparse's own complaints, turned into one line and exit 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        required = "the following arguments are required: "
        if message.startswith(required):
            message = f"expected the option {message[len(required):]}, got nothing"
        elif message.startswith("one of the arguments "):
            options = message[len("one of the arguments "):].replace(" is required", "")
            message = f"expected one of {options}, got none of them"
        else:
            match = re.match(r"(argument [^:]+: )invalid choice: (.+?) \(choose from (.+)\)$", message)
            if match:
                message = f"{match[1]}expected one of {match[3]}, got {match[2]}"
        raise _UsageError(f"{self.prog}: {message}")


# ---------------------------------------------------------------------------
# Argument types: each says what it expected and what it got.


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(expected("a number", text)) from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(expected("a finite number", text))
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(expected("an integer", text)) from None


def parse_p_grid(text: str) -> list[float]:
    """``START:STOP:STEP`` (STOP included) → list of p in [0, 1]."""
    parts = text.split(":")
    if len(parts) != 3:
        raise InvalidInputError(expected("a p-grid START:STOP:STEP", text))
    try:
        start, stop, step = (float(x) for x in parts)
    except ValueError:
        raise InvalidInputError(expected("a p-grid START:STOP:STEP of numbers", text)) from None
    if not all(math.isfinite(v) for v in (start, stop, step)) or step <= 0 or start > stop:
        raise InvalidInputError(expected("a p-grid with START ≤ STOP and STEP > 0", text))
    if start < 0 or stop > 1:
        raise InvalidInputError(expected("a p-grid inside [0, 1]", text))
    span = (stop - start) / step
    if not math.isfinite(span) or span >= 100_000:
        raise InvalidInputError(expected("a p-grid of at most 100000 points", text))
    count = int(math.floor(span + 1e-9)) + 1
    return [min(stop, start + k * step) for k in range(count)]


def parse_outcomes(text: str, source: str = "outcomes") -> list[int]:
    """A string of 0/1 characters (whitespace and commas ignored) → list of outcomes."""
    cleaned = "".join(ch for ch in text if ch not in " \t\r\n,")
    if not cleaned:
        raise InvalidInputError(expected(f"{source} with at least one 0/1 outcome", text[:40]))
    bad = next((ch for ch in cleaned if ch not in "01"), None)
    if bad is not None:
        raise InvalidInputError(expected(f"{source} made of 0 and 1 only", bad))
    return [int(ch) for ch in cleaned]


def read_text_file(path: str, what: str) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(expected(f"a readable {what}", f"{path} ({exc.__class__.__name__})")) from None


# ---------------------------------------------------------------------------
# Shared options


#: The paper's tab:validation_parameters: what an option left out means.
RULE_DEFAULTS = {"p0": 0.95, "tau_accept": 0.95, "tau_reject": 0.05, "min_rollouts": 30, "max_rollouts": 100,
                 "prior_alpha": 1.0, "prior_beta": 1.0}


def add_rule_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("decision rule (defaults: the paper's tab:validation_parameters)")
    g.add_argument("--rule-file", help="a rule TOML (as `clearance design --out` writes); "
                                       "replaces the options below")
    g.add_argument("--p0", type=_float, help="required capability p0 (default 0.95)")
    g.add_argument("--tau-accept", type=_float, help="approve when q_n ≥ τ_A (default 0.95)")
    g.add_argument("--tau-reject", type=_float, help="reject when q_n ≤ τ_R (default 0.05)")
    g.add_argument("--min-rollouts", type=_int, help="N_min: no decision before (default 30)")
    g.add_argument("--max-rollouts", type=_int, help="N_max: horizon (default 100)")
    g.add_argument("--prior-alpha", type=_float, help="Beta prior α0 (default 1)")
    g.add_argument("--prior-beta", type=_float, help="Beta prior β0 (default 1)")


def add_json_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def rule_option(args: argparse.Namespace, key: str) -> Any:
    """A rule option as given, else the paper's default."""
    value = getattr(args, key, None)
    return RULE_DEFAULTS[key] if value is None else value


def _given_rule_options(args: argparse.Namespace) -> list[str]:
    return [f"--{k.replace('_', '-')}" for k in RULE_DEFAULTS if getattr(args, k, None) is not None]


def rule_file_rule(args: argparse.Namespace):
    """The rule of ``--rule-file``, or None; refuses rule options given beside it."""
    path = getattr(args, "rule_file", None)
    if path is None:
        return None
    given = _given_rule_options(args)
    if given:
        raise InvalidInputError(expected(f"either --rule-file or {given[0]}", "both"))
    from clearance.rulefile import load_rule_file

    return load_rule_file(path)[0]


def bayes_rule_from_args(args: argparse.Namespace):
    from clearance.stats import BayesianRule, BetaPrior

    from_file = rule_file_rule(args)
    if from_file is not None:
        if not isinstance(from_file, BayesianRule):
            raise InvalidInputError(expected("a bayes rule file for this command", from_file.name))
        return from_file
    return BayesianRule(
        p0=rule_option(args, "p0"),
        tau_accept=rule_option(args, "tau_accept"),
        tau_reject=rule_option(args, "tau_reject"),
        prior=BetaPrior(rule_option(args, "prior_alpha"), rule_option(args, "prior_beta")),
        min_rollouts=rule_option(args, "min_rollouts"),
        max_rollouts=rule_option(args, "max_rollouts"),
    )


def rule_from_args(args: argparse.Namespace):
    """The rule ``--rule NAME`` with only the options that rule uses (the others are not checked
    against it: ``--rule sprt --max-rollouts 10`` does not meet the Bayesian N_min of 30)."""
    from clearance.stats import ClopperPearsonRule, EmpiricalRule, SPRTRule, SuccessRunRule

    name = getattr(args, "rule", "bayes")
    from_file = rule_file_rule(args)
    if from_file is not None:
        return from_file
    if name == "bayes":
        return bayes_rule_from_args(args)
    p0, n_max = rule_option(args, "p0"), rule_option(args, "max_rollouts")
    unused = [o for o in _given_rule_options(args) if o not in RULE_OPTIONS_USED[name]]
    if unused:
        raise InvalidInputError(expected(f"options the {name} rule uses ({', '.join(RULE_OPTIONS_USED[name])})",
                                         unused[0]))
    if name == "empirical":
        return EmpiricalRule(p0=p0, rollouts=n_max)
    if name == "clopper-pearson":
        return ClopperPearsonRule(p0=p0, confidence=args.confidence, rollouts=n_max)
    if name == "success-run":
        return SuccessRunRule(reliability=p0, confidence=args.confidence)
    return SPRTRule(p0=p0, p1=args.sprt_p1, alpha=args.sprt_alpha, beta=args.sprt_beta,
                    min_rollouts=getattr(args, "min_rollouts", None) or 1, max_rollouts=n_max)


#: Which shared rule options each comparator reads. --max-rollouts is the common horizon that
#: savings are measured against, so every rule accepts it.
RULE_OPTIONS_USED = {
    "empirical": ("--p0", "--max-rollouts"),
    "clopper-pearson": ("--p0", "--max-rollouts"),
    "success-run": ("--p0", "--max-rollouts"),
    "sprt": ("--p0", "--min-rollouts", "--max-rollouts"),
}


# ---------------------------------------------------------------------------
# Output


def emit(args: argparse.Namespace, payload: dict[str, Any], table: Callable[[], None]) -> None:
    if getattr(args, "json", False):
        sys.stdout.write(json.dumps(payload, indent=2, default=_json_default) + "\n")
    else:
        table()


def _json_default(obj: object) -> object:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def escape(text: str) -> str:
    """User text (names, paths, reprs) printed through rich without being read as markup."""
    from rich.markup import escape as rich_escape

    return rich_escape(str(text))


def console():
    from rich.console import Console

    return Console(highlight=False)


def fmt_prob(x: float, complement: float | None = None) -> str:
    """A probability for people: tiny values in scientific notation, values near 1 as 1 − ε.

    ``complement`` is 1 − x computed directly (e.g. the risk beside q): near 1, x itself has
    lost the digits that matter.
    """
    if x == 0.0:
        return "0"
    if x < 1e-4:
        return f"{x:.4g}"
    eps = complement if complement is not None else 1.0 - x
    if eps < 1e-4:
        if eps > 0:
            return f"1 − {eps:.3g}"
        return "1" if x == 1.0 and complement is None else "1 − <1e-300"
    return f"{x:.4f}"


def decision_style(decision: str) -> str:
    return {"approve": "bold green", "reject": "bold red"}.get(decision, "bold yellow")


# ---------------------------------------------------------------------------
# Commands of the statistics core


def cmd_posterior(args: argparse.Namespace) -> int:
    from clearance.stats._checks import check_counts

    s, n = check_counts(args.successes, args.trials)
    rule = bayes_rule_from_args(args)
    # The posterior judges the evidence as it stands, so more than N_max trials is allowed.
    if n > rule.max_rollouts:
        rule = rule.with_max_rollouts(n)
    post = rule.prior.update(s, n)
    lo, hi = post.credible_interval(0.95)
    decision = rule.decide(s, n).value
    payload = {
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
        "tau_accept": rule.tau_accept,
        "tau_reject": rule.tau_reject,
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
    rule = bayes_rule_from_args(args)
    result = run_sequential(rule, outcomes)
    decision = result.decision.value
    payload = {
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


def false_approval_summary(rule) -> dict[str, Any]:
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
        row = {"p": float(p), "approve": float(a), "reject": float(r), "undecided": float(u),
               "expected_rollouts": float(e), "saving": 1.0 - float(e) / horizon}
        if args.stopping_time:
            # The law of the stopping time N_π: P(N_π = n) for n = 1 … N_max.
            row["stopping_time_pmf"] = [float(x) for x in oc.stopping_time_pmf[k, 1:]]
        rows.append(row)
    payload = {"rule": rule.describe(), "false_approval_rate": far, "false_approval": fa,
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

    rule = bayes_rule_from_args(args)
    b = approval_boundary(rule, args.trials)
    rows = [
        {"successes": int(s), "approval_probability": float(q), "decision": d.value}
        for s, q, d in zip(b.successes, b.statistic, b.decisions)
    ]
    payload = {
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

    rule = bayes_rule_from_args(args)
    pp = predictive_probability(rule, args.successes, args.trials)
    payload = {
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

    rule = bayes_rule_from_args(args)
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


def cmd_design(args: argparse.Namespace) -> int:
    from clearance.rulefile import rule_file_text, write_rule_file
    from clearance.stats import BayesianRule, BetaPrior, operating_characteristics
    from clearance.stats.design import DesignRequirements, design_rule

    if args.out is not None:
        _check_new_output(Path(args.out), args.force, "rule file")  # before the search, not after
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


def print_design(p: dict[str, Any], req) -> None:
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


def check_output_beside_ledger(out: Path, ledger: Path, force: bool, what: str) -> None:
    """An output never lands on evidence: not the ledger (nor its -wal/-shm/.lock), and not
    an existing file without --force; checked before any work."""
    real = ledger.resolve()
    if out.resolve() in {real, *(real.with_name(real.name + s) for s in ("-wal", "-shm", ".lock"))}:
        raise InvalidInputError(expected(f"a {what} path other than the ledger", str(out)))
    if out.exists() and out.is_file() and _is_ledger(out):
        raise InvalidInputError(expected(f"a {what} path that is not a ledger", str(out)))
    _check_new_output(out, force, what)


def _is_ledger(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(16) == b"SQLite format 3\x00"
    except OSError:
        return False


def _check_new_output(path: Path, force: bool, what: str) -> None:
    """An output path is checked before any work: its directory exists, and an existing file
    is replaced only with --force (and never when it is a ledger)."""
    if path.is_dir():
        raise InvalidInputError(expected(f"a file path for the {what}", f"the directory {path}"))
    if not path.parent.is_dir():
        raise InvalidInputError(expected(f"an existing directory for the {what}", str(path.parent)))
    if path.exists() and not force:
        raise InvalidInputError(expected(f"a new file for the {what} (or --force to replace {path})",
                                         "an existing file"))
    import os

    writable = os.access(path, os.W_OK) if path.exists() else os.access(path.parent, os.W_OK | os.X_OK)
    if writable and not path.exists():
        try:  # /proc and friends pass access(); only a real create tells, before any work
            path.touch(exist_ok=False)
            path.unlink()
        except OSError:
            writable = False
    if not writable:
        raise InvalidInputError(expected(f"a writable path for the {what}", str(path)))


# ---------------------------------------------------------------------------
# Validation


def _load_campaign_inputs(args: argparse.Namespace):
    from clearance.domains import get_domain, load_conditions
    from clearance.policies import load_controller
    from clearance.safety import load_spec_toml

    domain = get_domain(args.domain)
    chosen = args.conditions or getattr(domain, "default_conditions", None) or sorted(domain.presets())[0]
    conditions = load_conditions(domain, chosen)
    spec = load_spec_toml(args.spec) if args.spec else domain.default_spec()
    spec.check_quantities(domain.outcome_quantities)
    controller = load_controller(args.controller, domain, trust_model_code=args.trust_model_code,
                                 vecnormalize=getattr(args, "vecnormalize", None))
    return domain, conditions, spec, controller


def _check_ledger_target(args: argparse.Namespace) -> None:
    if args.ledger is None:
        return
    path = Path(args.ledger)
    if path.exists() and path.is_dir():
        raise InvalidInputError(expected("a ledger file path", f"{path} (a directory)"))
    if not path.exists():
        if args.resume:
            raise InvalidInputError(expected("an existing ledger to resume", str(path)))
        if not path.parent.exists():
            raise InvalidInputError(expected("a ledger path in an existing directory", str(path)))
        import os

        if not os.access(path.parent, os.W_OK):
            raise InvalidInputError(expected("a writable ledger directory", str(path.parent)))


def cmd_validate(args: argparse.Namespace) -> int:
    from clearance.api import Verdict
    from clearance.campaign import CampaignSettings

    if args.campaign is not None and not args.resume:
        raise InvalidInputError(expected("--campaign only with --resume", f"--campaign {args.campaign}"))
    if args.json_out:
        _check_new_output(Path(args.json_out), True, "--json-out file")
        if args.ledger and Path(args.json_out).resolve() == Path(args.ledger).resolve():
            raise InvalidInputError(expected("a --json-out path other than the ledger", args.json_out))
    rule = bayes_rule_from_args(args)
    calibration = None
    if args.calibrate_alpha is not None:
        rule, calibration = calibrate(rule, args.calibrate_alpha)
    _check_ledger_target(args)
    domain, conditions, spec, controller = _load_campaign_inputs(args)
    settings = CampaignSettings(
        domain=domain, controller=controller, conditions=conditions, spec=spec, rule=rule,
        master_seed=args.seed, fixed=args.fixed, workers=args.workers, batch_size=args.batch_size,
        on_error=args.on_error, ledger=args.ledger, resume=args.resume, campaign_id=args.campaign,
        domain_ref=args.domain, backend=make_backend(args), stall_timeout=args.stall_timeout,
    )
    summary = _run_with_progress(settings, quiet=args.json or args.quiet, label=controller.name)
    if calibration is not None:
        summary.payload["calibration"] = calibration
    verdict = Verdict.from_summary(summary, rule)
    payload = verdict.to_dict(trajectory=args.trajectory)
    if args.json_out:
        write_json_atomically(Path(args.json_out), payload)
    emit(args, payload, lambda: print_validation(summary.payload))
    return DECISION_EXIT[verdict.decision]


def write_json_atomically(path: Path, payload: dict[str, Any]) -> None:
    """``--json-out``: the verdict object written whole or not at all (write, fsync, rename)."""
    from clearance._files import write_text_atomically

    try:
        write_text_atomically(path, json.dumps(payload, indent=2, default=_json_default) + "\n")
    except OSError as exc:
        raise RuntimeFailure(expected(f"a writable --json-out {path}", exc.__class__.__name__)) from None


def calibrate(rule, alpha: float):
    """``--calibrate-alpha``: the smallest τ_A whose exact false-approval rate is ≤ alpha."""
    from clearance.stats import false_approval_rate
    from clearance.stats.design import calibrate_tau_accept

    calibrated = calibrate_tau_accept(rule, alpha)
    return calibrated, {"alpha": alpha, "given_tau_accept": rule.tau_accept,
                        "given_false_approval_rate": false_approval_rate(rule),
                        "tau_accept": calibrated.tau_accept,
                        "false_approval_rate": false_approval_rate(calibrated)}


def make_backend(args: argparse.Namespace):
    """``--backend local`` (default: worker processes here) or ``--backend ray [--address …]``."""
    if getattr(args, "backend", "local") == "ray":
        from clearance.rollout.ray_backend import RayBackend, import_ray

        import_ray()  # a clear error before any work when the extra is missing
        backend = RayBackend(address=args.address, num_cpus=args.workers,
                             stall_timeout=getattr(args, "stall_timeout", None) or 600.0)
        backend.preflight()  # an unreachable or missing cluster is refused before any work
        return backend
    if getattr(args, "address", None):
        raise InvalidInputError(expected("--address only with --backend ray", args.address))
    return None


def _run_with_progress(settings, *, quiet: bool, label: str):
    from clearance.campaign import run_campaign

    if quiet or not sys.stderr.isatty():
        return run_campaign(settings)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    columns = [TextColumn(f"[bold]{label}[/]"), BarColumn(), MofNCompleteColumn(),
               TextColumn("{task.fields[info]}"), TimeElapsedColumn()]
    with Progress(*columns, console=console_err(), transient=False) as bar:
        task = bar.add_task("validate", total=settings.rule.max_rollouts, info="")

        def update(p) -> None:
            q = "—" if p.n == 0 else fmt_prob(p.approval_probability)
            bar.update(task, completed=p.n,
                       info=f"S={p.successes} F={p.failures} q={q} {p.decision} (computed {p.computed})")

        return run_campaign(settings, progress=update)


def console_err():
    from rich.console import Console

    return Console(stderr=True, highlight=False)


def print_validation(p: dict[str, Any]) -> None:
    from rich.table import Table

    c = console()
    d = p["decision"]
    mode = "fixed-N" if p["mode"] == "fixed" else "sequential"
    label = "INCONCLUSIVE (continue)" if p.get("inconclusive") else d.upper()
    c.print(f"[{decision_style(d)}]{label}[/]  {escape(p['controller']['name'])} under {escape(p['conditions'])} "
            f"({mode}, N_π = {p['stopping_time']}, seed {p['master_seed']})")
    if p.get("inconclusive"):
        c.print(f"N_max = {p['rule']['max_rollouts']} was reached without a decision: the evidence neither approves "
                "nor rejects; more rollouts or a designed rule (clearance design) can settle it.")
    t = Table(show_header=False, box=None)
    t.add_row("evidence", f"n = {p['trials']}, S = {p['successes']}, F = {p['failures']}, "
                          f"prior Beta({p['rule']['prior_alpha']:g}, {p['rule']['prior_beta']:g})")
    t.add_row("empirical success p̂", f"{p['empirical_success_rate']:.3f} → empirical rule: {p['empirical_decision']}")
    q, risk = p["approval_probability"], p["false_approval_risk"]
    t.add_row(f"approval probability q = P(p ≥ {p['rule']['p0']:g})", fmt_prob(q, risk))
    t.add_row("false-approval risk 1 − q", fmt_prob(risk, q))
    lo, hi = p["credible_interval"]
    t.add_row("95 % credible interval", f"[{lo:.3f}, {hi:.3f}]")
    t.add_row("thresholds", f"τ_A = {p['rule']['tau_accept']:g}, τ_R = {p['rule']['tau_reject']:g}, "
                            f"N_min = {p['rule']['min_rollouts']}, N_max = {p['rule']['max_rollouts']}")
    if "calibration" in p:
        cal = p["calibration"]
        t.add_row("calibrated τ_A", f"{cal['tau_accept']:.6g} (false-approval rate {fmt_prob(cal['false_approval_rate'])}"
                                    f" ≤ {cal['alpha']:g}); given τ_A {cal['given_tau_accept']:g} had "
                                    f"{fmt_prob(cal['given_false_approval_rate'])}")
    if "sequential_decision" in p:
        t.add_row("sequential rule on the same outcomes",
                  f"{p['sequential_decision']} at n = {p['sequential_stopping_time']}")
    t.add_row("pass rate per constraint", ", ".join(f"{k} {v:.2f}" for k, v in p["constraint_pass_rates"].items()))
    t.add_row("end reasons", ", ".join(f"{k} {v}" for k, v in p["end_reasons"].items()))
    if p["errored_rollouts"]:
        t.add_row("[red]errored rollouts[/]", str(p["errored_rollouts"]))
    t.add_row("mean reward", f"{p['mean_reward']:.1f}")
    t.add_row("rollouts computed", f"{p['rollouts_computed']} ({p['steps']} steps in {p['wall_seconds']:.1f} s)")
    t.add_row("ledger", f"{p['ledger'] or '(not kept: no --ledger)'} campaign {p['campaign_id']}")
    c.print(t)


def cmd_export(args: argparse.Namespace) -> int:
    from clearance.policies.sb3 import read_sb3_zip

    out = Path(args.out)
    occupied = any(out.iterdir()) if out.is_dir() else out.exists()
    if occupied:  # never overwrite: an existing file, or a directory with anything in it
        raise InvalidInputError(expected("an output directory that is empty or does not exist", str(out)))
    model = Path(args.model)
    if not model.is_file():
        raise InvalidInputError(expected("an existing SB3 model zip", str(model)))
    policy = read_sb3_zip(model, name=args.name or model.stem)
    files = policy.save(out)
    payload = {"out": str(out), "name": policy.name, "files": [str(f) for f in files],
               "observation_dim": policy.observation_dim, "action_dim": policy.action_dim,
               "algorithm": policy.source.get("algorithm")}
    emit(args, payload, lambda: console().print(f"exported {policy.name} ({payload['algorithm']}) to {out}"))
    return 0


def cmd_ledger(args: argparse.Namespace) -> int:
    from clearance.evidence import Ledger, export_campaign

    path = Path(args.ledger)
    if not path.is_file():
        raise InvalidInputError(expected("an existing ledger file", str(path)))
    if args.export:
        check_output_beside_ledger(Path(args.export), path, args.force, "export")
    with Ledger(path, create=False, readonly=True) as ledger:
        campaigns = ledger.campaigns()
        if args.export:
            campaign = ledger.campaign(args.campaign)
            out = export_campaign(ledger, campaign.id, args.export)
            payload: dict[str, Any] = {"exported": str(out), "campaign_id": campaign.id,
                                       "rollouts": ledger.count(campaign.id)}
            emit(args, payload, lambda: console().print(f"campaign {campaign.id}: {payload['rollouts']} rollouts → {out}"))
            return 0
        rows = [{"id": c.id, "controller": c.controller_name, "conditions": c.conditions.get("name"),
                 "mode": c.mode, "seed": c.master_seed, "status": c.status, "decision": c.decision,
                 "stopping_time": c.stopping_time, "rollouts": ledger.count(c.id), "created_at": c.created_at}
                for c in campaigns]

    def table() -> None:
        from rich.table import Table

        t = Table(title=str(path))
        for col in ("id", "controller", "conditions", "mode", "seed", "status", "decision", "N_π", "rollouts"):
            t.add_column(col)
        for r in rows:
            t.add_row(str(r["id"]), r["controller"], str(r["conditions"]), r["mode"], str(r["seed"]), r["status"],
                      str(r["decision"] or "—"), str(r["stopping_time"] or "—"), str(r["rollouts"]))
        console().print(t)

    emit(args, {"ledger": str(path), "campaigns": rows}, table)
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from clearance.train.objectives import shaping_parameters
    from clearance.train.steps import parse_overrides, parse_steps

    timesteps = parse_steps(args.timesteps, "--timesteps")
    every = parse_steps(args.checkpoint_every, "--checkpoint-every")
    try:
        from clearance.train.runner import TrainConfig, train
    except ImportError as exc:  # pragma: no cover - the train extra missing
        raise InvalidInputError(expected("the train extra (pip install 'clearance[train]')", str(exc))) from None
    cfg = TrainConfig(algo=args.algo, timesteps=timesteps, checkpoint_every=every, conditions=args.conditions,
                      seed=args.seed, out=Path(args.out), n_envs=args.n_envs, resume=args.resume,
                      threads=args.threads, objective=args.objective,
                      hyperparameters=parse_overrides(args.hp or []),
                      shaping=shaping_parameters(parse_overrides(args.shaping or [])),
                      warm_start=args.warm_start, run_name=args.run_name,
                      warm_start_options=parse_overrides(args.warm_start_option or []))
    from clearance.domains import get_domain, load_conditions

    load_conditions(get_domain("lunar-lander"), cfg.conditions)  # bad conditions fail before any work
    import importlib.util

    if importlib.util.find_spec("stable_baselines3") is None:
        raise InvalidInputError(expected("stable-baselines3 installed (pip install 'clearance[train]')",
                                         "not installed"))
    manifest = train(cfg, show_progress=not args.json)
    run = manifest["runs"][cfg.run]
    payload = {"out": str(cfg.out), "algo": cfg.algo, "checkpoints": run.get("checkpoints", []),
               "settings": run["settings"]}
    emit(args, payload, lambda: console().print(
        f"{cfg.algo}: {len(payload['checkpoints'])} checkpoints in {cfg.out} (manifest.json)"))
    return 0


def cmd_study(args: argparse.Namespace) -> int:
    from clearance.study.protocol import StudyConfig, run_study

    rule = bayes_rule_from_args(args)
    cfg = StudyConfig(zoo=Path(args.zoo), out=Path(args.out), conditions=args.conditions,
                      reference_rollouts=args.reference_rollouts, workers=args.workers, quick=args.quick,
                      seed=args.seed, rule=rule, backend=make_backend(args), baselines=tuple(args.baseline))
    from clearance.domains import get_domain, load_conditions

    load_conditions(get_domain("lunar-lander"), cfg.conditions)
    from clearance.report.study import write_study

    quiet = args.json
    result = write_study(run_study(cfg, log=(lambda m: None) if quiet else (lambda m: console_err().print(m))))
    payload = {"out": str(cfg.out), "index": str(cfg.out / "index.html"), **result}
    emit(args, payload, lambda: console().print(
        f"study of {len(result['controllers'])} controllers in {result['wall_seconds']:.0f} s → {cfg.out}/index.html"))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from clearance.report.html import write_report

    ledger = Path(args.ledger)
    if not ledger.is_file():
        raise InvalidInputError(expected("an existing ledger file", str(ledger)))
    check_output_beside_ledger(Path(args.out), ledger, args.force, "report")
    out = write_report(ledger, args.out, args.campaign)
    emit(args, {"report": str(out)}, lambda: console().print(f"report → {out}"))
    return 0


def cmd_audit(args: argparse.Namespace) -> int:
    from clearance.audit import DEFAULT_SAMPLE, audit_ledger

    sample = None if args.all else (args.sample if args.sample is not None else DEFAULT_SAMPLE)
    result = audit_ledger(args.ledger, campaign_id=args.campaign, sample=sample, seed=args.seed,
                          workers=args.workers, trust_model_code=args.trust_model_code)
    payload = {"ledger": args.ledger, "campaign_id": result.campaign_id, "checked": result.checked,
               "clean": result.clean, "mismatches": result.mismatches}

    def table() -> None:
        c = console()
        if result.clean:
            c.print(f"[bold green]AUDIT CLEAN[/]  {len(result.checked)} rows of campaign {result.campaign_id} "
                    "re-simulated from their seeds: every field identical")
        else:
            c.print(f"[bold red]AUDIT FAILED[/]  {len(result.mismatches)} differences in {len(result.checked)} "
                    f"re-simulated rows of campaign {result.campaign_id}:")
            for m in result.mismatches[:50]:
                c.print("  " + escape(m))

    emit(args, payload, table)
    return 0 if result.clean else EXIT_RUNTIME_FAILURE


def cmd_replay(args: argparse.Namespace) -> int:
    from clearance.replay import replay_rollout, save_gif

    ledger = Path(args.ledger)
    if not ledger.is_file():
        raise InvalidInputError(expected("an existing ledger file", str(ledger)))
    if args.index < 0:
        raise InvalidInputError(expected("a rollout index ≥ 0", args.index))
    if args.out:
        check_output_beside_ledger(Path(args.out), ledger, args.force, "animation")
    rep = replay_rollout(ledger, args.index, args.campaign, every=args.every,
                         trust_model_code=args.trust_model_code)
    out = save_gif(rep.frames, args.out) if args.out else None
    payload = {"index": args.index, "seed": rep.recorded.seed, "matches": rep.matches, "mismatches": rep.mismatches,
               "safe": rep.replayed.safe, "end_reason": rep.replayed.end_reason, "length": rep.replayed.length,
               "frames": len(rep.frames), "out": str(out) if out else None}

    def table() -> None:
        c = console()
        verdict = "[green]matches the ledger[/]" if rep.matches else "[red]DIFFERS from the ledger[/]"
        c.print(f"rollout {args.index} (seed {rep.recorded.seed}): {rep.replayed.end_reason}, "
                f"{'safe' if rep.replayed.safe else 'unsafe'}, {rep.replayed.length} steps — {verdict}")
        for m in rep.mismatches:
            c.print(f"  {m}")
        if out:
            c.print(f"animation ({len(rep.frames)} frames) → {out}")

    emit(args, payload, table)
    return 0 if rep.matches else EXIT_RUNTIME_FAILURE


def cmd_domains(args: argparse.Namespace) -> int:
    from clearance.domains import check_domain, get_domain, list_domains
    from clearance.domains.registry import entry_point_domains

    names = list_domains() + ([args.domain] if args.domain and args.domain not in list_domains() else [])
    plugins = entry_point_domains()
    rows = []
    for name in names:
        d = get_domain(name)
        if args.check:
            check_domain(d)
        doc = (type(d).__doc__ or sys.modules[type(d).__module__].__doc__ or "").strip().splitlines()
        source = f"entry point {plugins[name].value}" if name in plugins else ("module" if ":" in name else "built-in")
        rows.append({"name": name, "source": source, "checked": bool(args.check),
                     "description": doc[0] if doc else "", "presets": sorted(d.presets()),
                     "outcome_quantities": list(d.outcome_quantities),
                     "controllers": sorted(d.builtin_controllers()),
                     "spec": [c.text() for c in d.default_spec().constraints],
                     "parameters": {k: r.description for k, r in d.parameter_ranges().items()}})

    def table() -> None:
        from rich.table import Table

        t = Table(title="domains (use --domain NAME or --domain module:factory)")
        for col in ("domain", "from", "presets", "controllers", "default spec (all must hold)"):
            t.add_column(col)
        for r in rows:
            t.add_row(r["name"] + (" ✓" if r["checked"] else ""), r["source"], ", ".join(r["presets"]),
                      ", ".join(r["controllers"]), "; ".join(r["spec"]))
        console().print(t)

    emit(args, {"domains": rows}, table)
    return 0


def strongest_zoo_checkpoint(zoo: Path = Path("models"), study: Path = Path("study"), *,
                             safe: bool | None = None) -> Path | None:
    """The zoo's strongest checkpoint: the study's (highest reference capability) if a study
    was run, else the highest safe-landing rate seen during training. ``safe`` picks among the
    safety-aware runs (True), the reward zoo (False) or all (None)."""
    try:
        manifest = json.loads((zoo / "manifest.json").read_text())
    except (OSError, ValueError):
        return None

    def wanted(c: dict) -> bool:
        reward_zoo = c.get("run", c["algo"]) == c["algo"]
        return safe is None or reward_zoo != safe

    entries = {c["name"]: c for c in manifest.get("controllers", []) if wanted(c)}
    if not entries:
        return None
    try:
        summary = json.loads((study / "study.json").read_text())
        ranked = [summary["strongest"]] if safe is None else list(summary.get("strongest_by_run", {}).values())
        known = [n for n in ranked if n in entries and (zoo / entries[n]["dir"]).is_dir()]
        if known:
            caps = {r["controller"]: r.get("posterior mean", 0.0) for r in summary.get("ranking", [])}
            best = max(known, key=lambda n: caps.get(n, 0.0))
            return zoo / entries[best]["dir"]
    except (OSError, ValueError, KeyError, TypeError):
        pass
    rates = {ck["name"]: ck.get("training_safe_rate") or 0.0
             for run in manifest.get("runs", {}).values() for ck in run.get("checkpoints", [])}
    name = max(entries, key=lambda n: (rates.get(n, 0.0), entries[n]["timesteps"]))
    path = zoo / entries[name]["dir"]
    return path if path.is_dir() else None


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job on built-in defaults: the strongest reward-zoo checkpoint (high reward) and the
    strongest safety-aware checkpoint validated side by side under `paper`."""
    picks = [("reward zoo", strongest_zoo_checkpoint(safe=False)), ("safe zoo", strongest_zoo_checkpoint(safe=True))]
    picks = [(label, path) for label, path in picks if path is not None] or [("built-in", None)]
    import contextlib
    import io

    verdicts, code = [], EXIT_CONTINUE
    for label, path in picks:
        argv = ["validate", "--controller", str(path) if path else "tuned-heuristic", "--conditions", "paper",
                "--seed", "0"] + (["--json"] if args.json else [])
        parsed = build_parser().parse_args(argv)
        if args.json:  # one JSON object for the whole demo
            buffer = io.StringIO()
            with contextlib.redirect_stdout(buffer):
                code = cmd_validate(parsed)
            verdicts.append({"zoo": label, **json.loads(buffer.getvalue())})
        else:
            console().print(f"[bold]{label}[/]: {escape(path or 'tuned-heuristic')}")
            code = cmd_validate(parsed)
    if args.json:
        sys.stdout.write(json.dumps({"demo": verdicts}, indent=2, default=_json_default) + "\n")
    else:
        console().print("\nReward and empirical success are not deployment readiness: each decision above comes "
                        "from q = P(p ≥ p0 | evidence), not from the reward or p̂.")
    return code


# ---------------------------------------------------------------------------
# Parser


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="clearance", description="Bayesian deployment approval of learned controllers.")
    parser.add_argument("--version", action="version", version=f"clearance {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("posterior", help="posterior, approval probability and decision from counts")
    p.add_argument("--successes", type=_int, required=True, help="S: safe rollouts")
    p.add_argument("--trials", type=_int, required=True, help="n: rollouts")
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
    grid.add_argument("--p", type=_float, nargs="+", help="true capabilities p")
    grid.add_argument("--p-grid", help="START:STOP:STEP (STOP included)")
    add_rule_options(p)
    g = p.add_argument_group("comparator rules")
    p.add_argument("--stopping-time", action="store_true", help="include P(N_π = n) for every n in --json rows")
    g.add_argument("--confidence", type=_float, default=0.95, help="Clopper–Pearson / success-run confidence")
    g.add_argument("--sprt-p1", type=_float, default=0.99, help="SPRT alternative p1 > p0")
    g.add_argument("--sprt-alpha", type=_float, default=0.05, help="SPRT α: P(approve | p0)")
    g.add_argument("--sprt-beta", type=_float, default=0.10, help="SPRT β: P(reject | p1)")
    add_json_option(p)
    p.set_defaults(func=cmd_oc)

    p = sub.add_parser("boundary", help="approval probability and decision for every S at n trials")
    p.add_argument("--trials", type=_int, required=True)
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_boundary)

    p = sub.add_parser("predict", help="probability that continuing to N_max approves / rejects")
    p.add_argument("--successes", type=_int, required=True)
    p.add_argument("--trials", type=_int, required=True)
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_predict)

    p = sub.add_parser("plan", help="expected rollouts and P(approve) for assumed capabilities")
    p.add_argument("--assume-p", type=_float, nargs="+", default=[0.95, 0.97, 0.99], help="assumed true p")
    p.add_argument("--target-approval", type=_float, help="find the smallest N_max with P(approve | first p) ≥ this")
    p.add_argument("--search-limit", type=_int, default=5000, help="largest N_max searched")
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("design", help="the fewest rollouts that guarantee a false-approval rate (exact search)")
    p.add_argument("--p0", type=_float, default=0.95, help="required capability p0 (default 0.95)")
    p.add_argument("--alpha", type=_float, default=0.05,
                   help="guarantee sup_(p ≤ p0) P(approve | p) ≤ alpha (default 0.05)")
    p.add_argument("--p1", type=_float, default=0.99, help="a capability that should be approved (default 0.99)")
    p.add_argument("--power", type=_float, default=0.8, help="P(approve | p1) ≥ power (default 0.8)")
    p.add_argument("--max-budget", type=_int, default=1000, help="largest N_max searched (default 1000)")
    p.add_argument("--objective", choices=["en-p1", "en-p0", "max-n"], default="en-p1",
                   help="minimise E[N | p1] (default), E[N | p0] or N_max")
    p.add_argument("--prior-alpha", type=_float, default=1.0, help="Beta prior α0 (default 1)")
    p.add_argument("--prior-beta", type=_float, default=1.0, help="Beta prior β0 (default 1)")
    p.add_argument("--search-prior", action="store_true",
                   help="also search the prior among Beta(1,1), Beta(.5,.5), Beta(2,1), Beta(1,2)")
    p.add_argument("--out", help="write the rule to this TOML file (use it with --rule-file)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")
    add_json_option(p)
    p.set_defaults(func=cmd_design)

    p = sub.add_parser("validate", help="validate a controller by rollouts and decide")
    p.add_argument("--controller", required=True,
                   help="built-in name (tuned-heuristic, heuristic, random), exported policy dir, RL Zoo run folder, "
                        "sb3:PATH.zip, onnx:PATH.onnx or module:callable")
    p.add_argument("--domain", default="lunar-lander", help="domain name or module:factory (default lunar-lander)")
    p.add_argument("--conditions", help="a preset of the domain or FILE.toml (default: the domain's own; "
                                        "paper for lunar-lander: nominal | paper | stress)")
    p.add_argument("--spec", help="safety spec TOML (default: the paper's six touchdown constraints)")
    add_rule_options(p)
    p.add_argument("--json-out", metavar="FILE", help="also write the --json object to FILE (atomically)")
    p.add_argument("--calibrate-alpha", type=_float, metavar="ALPHA",
                   help="replace τ_A by the smallest value whose exact false-approval rate is ≤ ALPHA")
    p.add_argument("--fixed", action="store_true", help="run all N_max rollouts; decide once at N_max")
    p.add_argument("--workers", type=_int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--batch-size", type=_int, default=16, help="environments stepped together per worker")
    p.add_argument("--backend", choices=["local", "ray"], default="local",
                   help="local worker processes (default) or Ray tasks (the ray extra)")
    p.add_argument("--address", help="Ray to use: local (a private instance), auto (the cluster `ray start` recorded) "
                                     "or HOST:PORT; default RAY_ADDRESS, else local")
    p.add_argument("--stall-timeout", type=_float, default=600.0,
                   help="stop (exit 4) when no rollout finishes for this many seconds (default 600)")
    p.add_argument("--seed", type=_int, default=0, help="master seed of the campaign (default 0)")
    p.add_argument("--ledger", help="SQLite evidence ledger to write (default: keep evidence in memory only)")
    p.add_argument("--resume", action="store_true", help="continue the ledger's last (or --campaign) campaign")
    p.add_argument("--campaign", type=_int, help="campaign id to resume")
    p.add_argument("--on-error", choices=["fail", "abort"], default="fail",
                   help="an errored rollout counts unsafe (fail, default) or stops the campaign (abort)")
    p.add_argument("--trust-model-code", action="store_true",
                   help="load SB3 zips with SB3's own loader (unpickles and runs code in the file)")
    p.add_argument("--vecnormalize", metavar="FILE",
                   help="SB3 VecNormalize statistics of an sb3: zip (default: found where RL Zoo puts them)")
    p.add_argument("--trajectory", action="store_true", help="include q_n per n and the seeds in --json")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_json_option(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("export", help="export a SB3 zip to the numpy policy format (no pickle)")
    p.add_argument("model", help="SB3 model zip")
    p.add_argument("out", help="output directory")
    p.add_argument("--name", help="controller name stored in the export (default: the file stem)")
    add_json_option(p)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("ledger", help="list a ledger's campaigns, or export one to CSV / JSON")
    p.add_argument("ledger")
    p.add_argument("--campaign", type=_int, help="campaign id (default: the last)")
    p.add_argument("--export", help="write the campaign's rollouts to OUT.csv or OUT.json")
    p.add_argument("--force", action="store_true", help="replace an existing --export file (never a ledger)")
    add_json_option(p)
    p.set_defaults(func=cmd_ledger)

    p = sub.add_parser("train", help="train PPO or SAC on the testbed with frozen checkpoints (the zoo)")
    p.add_argument("--algo", choices=["ppo", "sac"], required=True)
    p.add_argument("--timesteps", default="10M", help="total steps: 10M, 2.5e6, 500k (default 10M)")
    p.add_argument("--checkpoint-every", default="1M", help="freeze a checkpoint every … steps (default 1M)")
    p.add_argument("--conditions", default="paper", help="operating conditions during training (default paper)")
    p.add_argument("--seed", type=_int, default=0)
    p.add_argument("--out", default="models", help="zoo directory (default models/)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--n-envs", type=_int, help="parallel environments (default: 16 for PPO, 4 for SAC)")
    p.add_argument("--threads", type=_int, default=1, help="torch threads (default 1)")
    p.add_argument("--objective", choices=["reward", "spec", "lagrangian"], default="reward",
                   help="reward: the domain's reward (the reward zoo); spec: plus shaping from the safety spec "
                        "(the safe zoo, safe-ALGO-…); lagrangian: spec plus learned per-constraint multipliers")
    p.add_argument("--warm-start", metavar="CONTROLLER",
                   help="behaviour-clone this built-in controller (with DAgger) before RL, e.g. tuned-heuristic")
    p.add_argument("--warm-start-option", action="append", metavar="KEY=VALUE",
                   help="override one warm-start setting, e.g. action_std=0.05 or critic_warmup_steps=500000")
    p.add_argument("--run-name", help="the run's name in the manifest and its checkpoints' prefix "
                                      "(default: ppo, safe-ppo, lagrangian-ppo by objective)")
    p.add_argument("--shaping", action="append", metavar="KEY=VALUE",
                   help="override one shaping parameter of --objective spec/lagrangian (repeatable), e.g. "
                        "--shaping safe_bonus=200 --shaping multiplier_lr=0.2")
    p.add_argument("--hp", action="append", metavar="KEY=VALUE",
                   help="override one hyperparameter (repeatable), e.g. --hp ent_coef=0.001 --hp net_arch=[128,128]")
    add_json_option(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("study", help="the paper's protocol over a zoo: tables, figures, README, index.html")
    p.add_argument("--zoo", default="models", help="zoo directory with manifest.json (default models/)")
    p.add_argument("--conditions", default="paper")
    p.add_argument("--out", default="study", help="output directory (default study/); its ledger is reused")
    p.add_argument("--reference-rollouts", type=_int, default=1000)
    p.add_argument("--workers", type=_int)
    p.add_argument("--seed", type=_int, default=0)
    p.add_argument("--quick", action="store_true", help="first and last checkpoint per algorithm, few rollouts")
    p.add_argument("--baseline", nargs="*", default=["tuned-heuristic"],
                   help="built-in controllers studied beside the zoo (default: tuned-heuristic; none: --baseline)")
    p.add_argument("--backend", choices=["local", "ray"], default="local")
    p.add_argument("--address", help="Ray to use (with --backend ray): local, auto or HOST:PORT; default RAY_ADDRESS, "
                                     "else local")
    add_rule_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_study)

    p = sub.add_parser("report", help="one self-contained HTML report of a campaign")
    p.add_argument("ledger")
    p.add_argument("--campaign", type=_int, help="campaign id (default: the last)")
    p.add_argument("--out", required=True, help="report.html")
    p.add_argument("--force", action="store_true", help="replace an existing --out file (never a ledger)")
    add_json_option(p)
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("audit", help="re-simulate recorded rollouts from their seeds and compare every field bitwise")
    p.add_argument("ledger")
    p.add_argument("--campaign", type=_int, help="campaign id (default: the last)")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--sample", type=_int, help="rows drawn at random (default 20)")
    how.add_argument("--all", action="store_true", help="every row")
    p.add_argument("--seed", type=_int, help="seed of the row draw (default: fresh OS entropy)")
    p.add_argument("--workers", type=_int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--trust-model-code", action="store_true", help="as the campaign was run")
    add_json_option(p)
    p.set_defaults(func=cmd_audit)

    p = sub.add_parser("replay", help="re-run one rollout from its seed, check it, save an animation")
    p.add_argument("ledger")
    p.add_argument("--index", type=_int, required=True)
    p.add_argument("--campaign", type=_int)
    p.add_argument("--out", help="rollout.gif")
    p.add_argument("--force", action="store_true", help="replace an existing --out file (never a ledger)")
    p.add_argument("--every", type=_int, default=2, help="keep a frame every N steps (default 2)")
    p.add_argument("--trust-model-code", action="store_true")
    add_json_option(p)
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("domains", help="list the domains, their presets, controllers and default specs")
    p.add_argument("--domain", help="also describe this module:factory domain")
    p.add_argument("--check", action="store_true",
                   help="check each domain against the protocol (check_domain: presets, controllers, "
                        "a short episode per preset, twice with the same seeds)")
    add_json_option(p)
    p.set_defaults(func=cmd_domains)

    p = sub.add_parser("demo", help="the main job on built-in defaults (what `make demo` runs)")
    add_json_option(p)
    p.set_defaults(func=cmd_demo)

    return parser


def _interrupt_on_signals() -> None:
    """SIGTERM (CI cancellation, ``docker stop``, Kubernetes) and SIGHUP end a run the way
    Ctrl-C does: workers stopped, the campaign recorded as ``interrupted``, exit 4."""
    import signal

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    for sig in (signal.SIGTERM, signal.SIGHUP):
        # A signal ignored by whoever started us stays ignored (`nohup` ignores SIGHUP on purpose).
        if signal.getsignal(sig) is not signal.SIG_IGN:
            signal.signal(sig, handler)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    _interrupt_on_signals()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help()
            return EXIT_BAD_INPUT
        try:
            code = int(args.func(args))
        except SystemExit as exc:  # nothing but argparse may end the gate through SystemExit
            print(f"clearance: expected the command to finish, got a SystemExit({exc.code!r}); no decision",
                  file=sys.stderr)
            return EXIT_RUNTIME_FAILURE
        return code
    except _UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except ClearanceError as exc:
        print(f"clearance: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        what = f" ({exc})" if str(exc) else ""
        print(f"clearance: interrupted{what}: finished rollouts are in the ledger (status interrupted); run the same "
              "command with --resume to continue", file=sys.stderr)
        return EXIT_RUNTIME_FAILURE
    except BrokenPipeError:
        return EXIT_RUNTIME_FAILURE
    except Exception as exc:  # a bug, not bad input: still one line, and never a passing exit code
        import os

        if os.environ.get("CLEARANCE_DEBUG"):
            raise
        print(f"clearance: internal error ({exc.__class__.__name__}: {exc}); rerun with CLEARANCE_DEBUG=1 for "
              "the traceback", file=sys.stderr)
        return EXIT_RUNTIME_FAILURE


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
