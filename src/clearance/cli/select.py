"""``clearance select``: which of many candidates to deploy, with a family-wise guarantee."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from clearance.cli.common import (
    DECISION_EXIT,
    add_json_option,
    console,
    console_err,
    decision_style,
    emit,
    escape,
    float_arg,
    fmt_prob,
    int_arg,
    workers_arg,
)
from clearance.errors import InvalidInputError, expected

if TYPE_CHECKING:
    from clearance.runs.selection import SelectionResult
    from clearance.stats import PosteriorRule

def cmd_select(args: argparse.Namespace) -> int:
    from clearance.cli.validate import make_backend
    from clearance.runs.select import selection_settings
    from clearance.runs.selection import run_selection

    settings = selection_settings(
        args.candidates, domain=args.domain, conditions=args.conditions, spec=args.spec,
        trust_model_code=args.trust_model_code, alpha=args.alpha, p0=_given(args.p0, 0.95), p1=_given(args.p1, 0.99),
        power=_given(args.power, 0.8), horizon=_given(args.max_rollouts, 1000), rule=_rule_file(args), goal=args.goal,
        best_threshold=args.best_threshold, budget=args.budget, batch=args.batch, ledger=args.ledger,
        master_seed=args.seed, independent_seeds=args.independent_seeds, workers=args.workers,
        backend=make_backend(args))
    quiet = args.json or args.verbosity < 0
    result = run_selection(settings, log=(lambda m: None) if quiet else (lambda m: console_err().print(escape(m))))
    emit(args, result.to_json(), lambda: print_selection(result))
    return DECISION_EXIT[result.decision]


def _given(value: Any, default: Any) -> Any:
    return default if value is None else value


def _rule_file(args: argparse.Namespace) -> PosteriorRule | None:
    """``--rule-file``'s rule (a bayes rule or a boundary table), refusing the design options beside it."""
    if args.rule_file is None:
        return None
    given = [f"--{k.replace('_', '-')}" for k in ("p0", "p1", "power", "max_rollouts") if getattr(args, k) is not None]
    if given:
        raise InvalidInputError(expected(f"either --rule-file or {given[0]}", "both"))
    from clearance.rulefile import load_rule_file
    from clearance.stats import PosteriorRule

    rule = load_rule_file(args.rule_file)[0]
    if not isinstance(rule, PosteriorRule):
        raise InvalidInputError(expected("a bayes or boundary rule file for select", rule.name))
    return rule


def print_selection(p: SelectionResult) -> None:
    from rich.table import Table

    c = console()
    head = f"[{decision_style(p.decision)}]{p.decision.upper()}[/]"
    c.print(f"{head}  chosen: {escape(p.chosen or 'none')} on {escape(p.domain)} under {escape(p.conditions)}, "
            f"spec {escape(p.spec)} (goal {p.goal}, {p.total_rollouts} rollouts"
            + (", budget exhausted" if p.budget_exhausted else "") + ")")
    t = Table(title="Candidates")
    for col in ("candidate", "S / n", "q", "decision", "P(best)", "rollouts"):
        t.add_column(col, justify="right")
    for row in p.candidates:
        decision = row.decision + (" (set aside)" if row.set_aside else "")
        q = "—" if row.approval_probability is None else fmt_prob(row.approval_probability)
        t.add_row(escape(row.name), f"{row.successes} / {row.trials}", q, decision, f"{row.probability_best:.3f}",
                  str(row.rollouts_computed))
    c.print(t)
    g = p.guarantee
    c.print(f"family-wise guarantee: P(approve any candidate with p < p0) ≤ {g['candidates']} × "
            f"{g['per_candidate_false_approval_rate']:.3g} = {g['family_wise_bound']:.4f} ≤ α = {g['alpha']:g} "
            f"({escape(g['method'])}); seeds {p.seeds}")
    if p.saving is not None:
        c.print(f"validating every candidate to a decision: ≈ {p.expected_rollouts_to_decide_all:,.0f} rollouts "
                f"expected (each candidate's predictive; E[N | p1] for one not yet sampled); this selection used "
                f"{p.total_rollouts:,} ({p.saving:.0%} saved)")


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    from clearance.cli.validate import add_backend_options

    p = sub.add_parser("select", help="which of many candidates to deploy: a family-wise false-approval guarantee")
    p.add_argument("candidates", nargs="+",
                   help="controller specs, a zoo (manifest.json or its folder), a folder of checkpoints, or a glob")
    p.add_argument("--goal", choices=["first", "best"], default="first",
                   help="stop at the first approval (default), or go on until the approved one is the best")
    p.add_argument("--best-threshold", type=float_arg, default=0.9,
                   help="--goal best: stop when an approved candidate has P(best) ≥ this (default 0.9)")
    p.add_argument("--alpha", type=float_arg, default=0.05, help="family-wise false-approval bound (default 0.05)")
    p.add_argument("--p0", type=float_arg, help="required capability (default 0.95)")
    p.add_argument("--p1", type=float_arg, help="a capability to approve with --power (default 0.99)")
    p.add_argument("--power", type=float_arg, help="per-candidate power at p1 (default 0.8)")
    p.add_argument("--max-rollouts", type=int_arg,
                   help="each candidate's horizon for the designed rule (default 1000)")
    p.add_argument("--rule-file", help="judge every candidate by this rule instead (k × its false approval ≤ alpha)")
    p.add_argument("--budget", type=int_arg, help="stop after this many rollouts in all")
    p.add_argument("--batch", type=int_arg, default=10,
                   help="most rollouts in one turn of a candidate (its turns grow 1, 1, 2, 4, … to this; default 10)")
    p.add_argument("--domain", default="lunar-lander", help="domain name or module:factory (default lunar-lander)")
    p.add_argument("--conditions", help="a preset of the domain or FILE.toml (default: the domain's own)")
    p.add_argument("--spec", help="safety spec TOML (default: the domain's)")
    p.add_argument("--ledger", help="SQLite ledger: one campaign per candidate, resumable (default: not kept)")
    p.add_argument("--seed", type=int_arg, default=0, help="master seed (default 0)")
    p.add_argument("--independent-seeds", action="store_true",
                   help="a master seed per candidate instead of common seeds (the guarantee is the same)")
    p.add_argument("--workers", type=workers_arg, default=None, help="worker processes (default: all cores)")
    p.add_argument("--trust-model-code", action="store_true", help="load SB3 zips with SB3's own loader")
    add_backend_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_select)
