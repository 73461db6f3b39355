"""``clearance falsify``, ``estimate`` and ``sensitivity``: where, how often and why it fails.

Their rollouts are search campaigns in the ledger (never approval evidence). Exit codes:
0 — the command found what it looked for (failures; an estimate at the target error; the
indices); 3 — it did not (no failure in the budget: that is not "safe"; an estimate whose
diagnostics fail or whose target error was not reached); 2 — bad input; 4 — runtime failure.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clearance.cli.common import (
    add_json_option,
    add_quiet_option,
    batch_size_arg,
    bounded_int,
    check_new_output,
    console,
    emit,
    escape,
    float_arg,
    int_arg,
    workers_arg,
)
from clearance.cli.validate import (
    add_backend_options,
    add_input_options,
    check_ledger_target,
    load_campaign_inputs,
    make_backend,
)
from clearance.cli.zoo_run import resolve_zoo_options
from clearance.errors import EXIT_APPROVE, EXIT_CONTINUE

if TYPE_CHECKING:
    from clearance.search.estimate import EstimateResult
    from clearance.search.falsify import FalsifyResult
    from clearance.search.runner import SearchSettings
    from clearance.search.sensitivity import SensitivityResult


def _settings(args: argparse.Namespace) -> SearchSettings:
    from clearance.search.runner import SearchSettings

    resolve_zoo_options(args)
    check_ledger_target(args)
    got = load_campaign_inputs(args)
    s = got.settings(SearchSettings, master_seed=args.seed, workers=args.workers, batch_size=args.batch_size,
                     backend=make_backend(args), ledger=args.ledger, stall_timeout=args.stall_timeout,
                     require_isolation=args.require_isolation)
    notice = s.isolation_notice()
    if notice and args.verbosity >= 0:
        print(f"clearance: {notice}", file=sys.stderr)
    return s


def _progress(args: argparse.Namespace, what: str) -> Any:
    if args.verbosity < 0:
        return None
    from clearance.cli.progress import SearchLine

    return SearchLine(what)


def cmd_falsify(args: argparse.Namespace) -> int:
    from clearance.search.falsify import falsify

    if args.emit_conditions:
        check_new_output(Path(args.emit_conditions), args.force, "--emit-conditions file")
    s = _settings(args)
    line = _progress(args, "falsify")
    result = falsify(s, method=args.method, budget=args.budget, population=args.generation_size,
                     move_nuisance=args.move_nuisance, progress=line)
    if line:
        line.finish()
    payload = result.to_json()
    emitted = None
    if args.emit_conditions and result.stress is not None:
        from clearance.conditions.writer import write_conditions_toml

        write_conditions_toml(Path(args.emit_conditions), result.stress,
                              f"the failure region {args.method} found for {s.controller.name} under "
                              f"{s.conditions.name} (clearance falsify, seed {s.master_seed})")
        emitted = payload["emitted_conditions"] = args.emit_conditions
    emit(args, payload, lambda: _print_falsify(result, args.emit_conditions, emitted))
    return EXIT_APPROVE if result.failures else EXIT_CONTINUE


def _print_falsify(r: FalsifyResult, asked: str | None, emitted: str | None) -> None:
    c = console()
    n, f = len(r.results), r.failures
    if not f:
        c.print(f"[yellow]NO FAILURE FOUND[/] in {n} rollouts ({r.method}): this is not evidence of safety — "
                "a larger budget, another method, or `clearance validate` for an approval")
        return
    c.print(f"[red]{f} FAILURES[/] in {n} rollouts ({r.method}{', per-step nuisance moved' if r.moved_nuisance else ''}): "
            f"{1000.0 * f / n:.1f} per 1,000")
    if r.moved_nuisance:
        c.print("the dispersion's law is uniform: a moved draw is exactly as likely under it as the value it "
                "replaced, so members are ranked by G's density of their ζ, and each replays with its own draws")
    from rich.table import Table

    t = Table("mode", "violated most", "count", "also failed", "most likely member under G", box=None)
    for k, m in enumerate(r.modes[:10], 1):
        also = ", ".join(f"{c_} {v}" for c_, v in m.failed.items() if c_ != m.constraint)
        t.add_row(str(k), m.constraint, str(len(m.members)), also or "—", f"rollout {m.representative}")
    c.print(t)
    if len(r.modes) > 10:
        c.print(f"… and {len(r.modes) - 10} more modes (--json lists them all)")
    first = r.modes[0]
    cond = ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in first.conditions.items())
    c.print(f"largest mode's most likely member: {escape(cond)}")
    c.print("replay: " + escape(r.replay_command(first.representative) or "(run with --ledger to replay the rollouts found)"))
    c.print("progress: " + ", ".join(f"{st.rollouts}→{st.failures}" for st in r.progress[:: max(1, len(r.progress) // 8)]))
    if emitted:
        c.print(f"stress conditions: {escape(emitted)} (clearance validate --conditions {escape(emitted)} approves or "
                "rejects under them)")
    elif asked:
        c.print("[yellow]no stress conditions written[/]: fewer than two failures to concentrate on")


def cmd_estimate(args: argparse.Namespace) -> int:
    from clearance.search.estimate import check_estimate_options, estimate

    check_estimate_options(args.method, args.target_rse, args.confidence)  # before the ledger is touched
    s = _settings(args)
    line = _progress(args, "estimate")
    result = estimate(s, method=args.method, target_rse=args.target_rse, budget=args.budget,
                      stage_size=args.stage_size, confidence=args.confidence, rerun_failures=args.rerun_failures,
                      progress=line)
    if line:
        line.finish()
    emit(args, result.to_json(), lambda: _print_estimate(result))
    return EXIT_APPROVE if result.target_reached else EXIT_CONTINUE


def _print_estimate(r: EstimateResult) -> None:
    c = console()
    e, note = r.estimate, r.note()
    if e.estimate is None or e.confidence_interval is None:
        c.print(f"[yellow]NO ESTIMATE[/]: {escape(r.spending())}; {escape(note or '')}")
        return
    lo, hi = e.confidence_interval
    c.print(f"P(fail) ≈ {e.estimate:.3g}  [{lo:.3g}, {hi:.3g}] ({e.confidence:.0%} interval), relative standard "
            f"error {e.relative_standard_error:.3f} ({r.method})")
    plain = "—" if e.plain_rollouts_for_same_error is None else f"{e.plain_rollouts_for_same_error:.0f}"
    gain = "—" if r.gain is None else f"{r.gain:.2f}"
    c.print(f"{escape(r.spending())}: failures {e.failures}, effective failures {e.effective_failures:.1f}; "
            f"plain sampling needs {plain} for this error (×{gain})")
    g = r.proposal_gain
    if g is not None:
        most = "∞ (ζ alone decides)" if math.isinf(g.upper_bound) else f"×{g.upper_bound:.2f}"
        high = "∞" if math.isinf(g.upper_bound_high) else f"×{g.upper_bound_high:.2f}"
        ml = "no fit" if g.ml_gain is None or math.isinf(g.ml_gain) else f"×{g.ml_gain:.2f}"
        c.print(f"what a proposal over ζ can gain: {g.failures} failures re-run {g.reruns_each} times each "
                f"with fresh nuisance ({r.reruns} rollouts) fail again in {g.refail_rate:.1%}: at most "
                f"{most} ({high} at the upper end of that rate's 95 % interval), {ml} at maximum likelihood "
                f"— achieved ×{gain}")
    if note:
        c.print(f"[yellow]{escape(note)}[/]")


def cmd_sensitivity(args: argparse.Namespace) -> int:
    from clearance.search.sensitivity import sensitivity

    s = _settings(args)
    line = _progress(args, "sensitivity")
    result = sensitivity(s, base_samples=args.base_samples, progress=line)
    if line:
        line.finish()
    emit(args, result.to_json(), lambda: _print_sensitivity(result))
    return EXIT_APPROVE


def _print_sensitivity(r: SensitivityResult) -> None:
    from rich.table import Table

    from clearance.search.sensitivity import READING

    c = console()
    c.print(f"Sobol' indices from {len(r.results)} rollouts (base samples {r.base_samples}, "
            f"{r.margin.confidence:.0%} bootstrap intervals)")
    c.print(escape(READING))
    for output in ("margin", "failure"):
        if output == "failure" and r.failure is None:
            c.print(f"{output}: [yellow]{escape(r.failure_note or '')}[/]")
            continue
        t = Table("parameter", f"first ({output})", "interval", "total", "interval", box=None)
        for row in r.ranked(output):
            t.add_row(row.parameter, f"{row.first:.3f}", f"[{row.first_interval[0]:.3f}, {row.first_interval[1]:.3f}]",
                      f"{row.total:.3f}", f"[{row.total_interval[0]:.3f}, {row.total_interval[1]:.3f}]")
        c.print(t)


def _common(p: argparse.ArgumentParser, budget: int | None, budget_help: str = "") -> None:
    add_input_options(p)
    if budget is not None:
        p.add_argument("--budget", type=int_arg, default=budget, help=budget_help)
    p.add_argument("--workers", type=workers_arg, default=None, help="worker processes (default: all cores)")
    p.add_argument("--batch-size", type=batch_size_arg, default=None, help="environments stepped together per worker")
    add_backend_options(p)
    p.add_argument("--stall-timeout", type=float_arg, default=600.0,
                   help="stop (exit 4) when no rollout finishes for this many seconds (default 600)")
    p.add_argument("--seed", type=int_arg, default=0, help="master seed (the search's draws and every nuisance)")
    p.add_argument("--ledger", help="ledger to record the search campaign in (default: in memory only)")
    add_quiet_option(p)
    add_json_option(p)


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    from clearance.search import ESTIMATE_METHODS
    from clearance.search import FALSIFY_METHODS as METHODS

    p = sub.add_parser("falsify", help="search the operating conditions for failures: modes, most likely member, "
                                       "stress conditions")
    _common(p, 1000, "rollouts the search may spend (default 1000)")
    p.add_argument("--method", choices=list(METHODS), default=METHODS[0],
                   help="thompson (default: Thompson sampling on a fit of the margin), cma (CMA-ES), cem "
                        "(cross-entropy), sobol, random (plain sampling from G)")
    p.add_argument("--generation-size", type=bounded_int(2, 100_000), default=None,
                   help="rollouts per generation (default: the method's own)")
    p.add_argument("--emit-conditions", metavar="FILE",
                   help="write a conditions TOML concentrated on the failure region found")
    p.add_argument("--force", action="store_true", help="let --emit-conditions replace an existing file")
    p.add_argument("--move-nuisance", action="store_true",
                   help="move the per-step nuisance too (the lander's engine dispersion, tilted toward the lowest "
                        "margins found), on domains that can; each such failure is replayed with its draws")
    p.set_defaults(func=cmd_falsify)

    p = sub.add_parser("estimate", help="P(fail) under G by importance sampling, to a target relative error")
    _common(p, 20000, "rollouts at most (default 20000)")
    p.add_argument("--method", choices=list(ESTIMATE_METHODS), default=ESTIMATE_METHODS[0],
                   help="is-ce (importance sampling, cross-entropy proposal over the conditions; default), sis-ce "
                        "(sequential importance sampling: the per-step nuisance tilted, on domains that can move it) "
                        "or mc (plain sampling)")
    p.add_argument("--target-rse", type=float_arg, default=0.2, help="relative standard error to stop at (default 0.2)")
    p.add_argument("--stage-size", type=int_arg, default=200, help="rollouts per stage (default 200)")
    p.add_argument("--confidence", type=float_arg, default=0.95, help="interval level (default 0.95)")
    p.add_argument("--rerun-failures", type=int_arg, default=0, metavar="K",
                   help="re-run each failure the estimate used (50 at most) K times with fresh nuisance, and say what "
                        "any proposal over the conditions could gain (default 0: not measured)")
    p.set_defaults(func=cmd_estimate)

    p = sub.add_parser("sensitivity", help="Sobol' indices: which operating conditions drive the margin and failures")
    _common(p, None)
    p.add_argument("--base-samples", type=int_arg, default=256,
                   help="rows of the Saltelli design (a power of 2; rollouts = rows × (parameters + 3); default 256)")
    p.set_defaults(func=cmd_sensitivity)

