"""``clearance monitor``: watch an approved controller's field outcomes for a drop below p0.

Exit codes: 0 the input ended without an alarm (or ``--design`` printed its table), 1 the alarm
(the capability dropped below what was approved; also when a monitor already in alarm is run
again without ``--reset``), 2 bad input, 4 a runtime failure.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import IO, Any

from clearance.cli.common import add_json_option, console, emit, escape, float_arg, positive_float
from clearance.errors import EXIT_APPROVE, EXIT_REJECT, InvalidInputError, expected

#: Degradations the design table shows beside the one designed for.
LADDER = (0.01, 0.02, 0.03, 0.05, 0.10)


def _design(args: argparse.Namespace, p0: float) -> Any:
    from clearance.stats.monitoring import design_cusum

    in_control = args.in_control if args.in_control is not None else p0
    degraded = args.degraded if args.degraded is not None else round(in_control - 0.03, 12)
    if not 0.0 < degraded < in_control:
        raise InvalidInputError(expected(f"--degraded in (0, {in_control:g})", degraded))
    return design_cusum(in_control, degraded, args.arl)


def _design_rows(design: Any, posterior_mean: float | None) -> list[dict[str, Any]]:
    ps = sorted({design.in_control, design.degraded, *(round(design.in_control - d, 12) for d in LADDER
                                                          if design.in_control - d > 0)}, reverse=True)
    if posterior_mean is not None and posterior_mean > design.in_control:
        ps.insert(0, posterior_mean)
    rows = []
    for p in ps:
        label = ("posterior mean" if p == posterior_mean else "in control (false alarms)" if p == design.in_control
                 else "designed for" if p == design.degraded else "")
        arl, sd = design.average_run_length(p), design.run_length_sd(p)
        # Beyond what the solve resolves: null in JSON (not Infinity, which is no JSON), "> 10¹²" in the table.
        rows.append({"p": p, "average_run_length": arl if math.isfinite(arl) else None,
                     "sd": sd if math.isfinite(sd) else None, "role": label})
    return rows


def _print_design(design: Any, rows: list[dict[str, Any]]) -> None:
    from rich.table import Table

    t = Table(title=f"Bernoulli CUSUM: a safe episode −{design.down}, an unsafe one +{design.up}, alarm at "
                    f"≥ {design.threshold} (h = {design.threshold_llr:.3f} in log-likelihood units)")
    for col in ("capability p", "episodes to alarm (mean, exact)", "sd", ""):
        t.add_column(col)
    for r in rows:
        arl, sd = r["average_run_length"], r["sd"]
        t.add_row(f"{r['p']:.4f}", "> 10¹²" if arl is None else f"{arl:,.1f}", "—" if sd is None else f"{sd:,.1f}",
                  r["role"])
    console().print(t)


def _open_outcomes(name: str) -> IO[str]:
    if name == "-":
        return sys.stdin
    path = Path(name)
    if path.is_dir() or (path.exists() and path.is_char_device()):
        raise InvalidInputError(expected("a file of field outcomes (or - for standard input)", name))
    try:
        return open(path, encoding="utf-8", errors="strict")
    except OSError as exc:
        raise InvalidInputError(expected("a readable file of field outcomes", f"{name} ({exc.strerror})")) from None


def cmd_monitor(args: argparse.Namespace) -> int:
    from clearance.runs.approved import read_approved

    if args.campaign is None:
        if not args.design or args.p0 is None:
            raise InvalidInputError(expected("an approved campaign LEDGER[:ID] (or --design --p0 P to plan)", "none"))
        design = _design(args, args.p0)
        rows = _design_rows(design, None)
        emit(args, {"design": design.describe(), "table": rows}, lambda: _print_design(design, rows))
        return EXIT_APPROVE
    approved = read_approved(args.campaign, purpose="monitor")
    design = _design(args, approved.p0)
    rows = _design_rows(design, approved.posterior.mean)
    if args.design:
        emit(args, {"campaign": approved.ref, "design": design.describe(), "table": rows},
             lambda: _print_design(design, rows))
        return EXIT_APPROVE
    return _watch(args, approved, design, rows)


def _watch(args: argparse.Namespace, approved: Any, design: Any, rows: list[dict[str, Any]]) -> int:
    from clearance.runs.field import bounded_lines, read_field_outcomes
    from clearance.runs.monitor import run_monitor

    if not args.json and args.verbosity >= 0:
        _print_design(design, rows)
    stream = _open_outcomes(args.outcomes)
    try:
        result = run_monitor(approved, design, read_field_outcomes(bounded_lines(stream)),
                             state_path=Path(args.state) if args.state else None, reset=args.reset)
    finally:
        if stream is not sys.stdin:
            stream.close()
    alarm = result.alarm

    def table() -> None:
        out = console()
        if result.was_in_alarm:
            out.print(f"[bold red]ALARM[/] (still) since episode {alarm.episode if alarm else '?'}: the monitor of "
                      f"{escape(approved.ref)} is in alarm; investigate, then run with --reset", highlight=False)
        elif alarm is not None:
            out.print(f"[bold red]ALARM[/] at episode {alarm.episode}: {alarm.unsafe_in_run} unsafe of the last "
                      f"{alarm.run} episodes — the capability of {escape(approved.campaign.controller_name)} has "
                      f"dropped below {design.in_control:g} (false alarms every {design.arl_in_control:,.0f} "
                      "episodes on average while it has not)", highlight=False)
        else:
            out.print(f"OK  {result.episodes} episodes counted ({result.unsafe} unsafe), statistic "
                      f"{result.statistic} of {design.threshold}; no alarm", highlight=False)
        out.print(f"state → {escape(str(result.state_path))}", highlight=False)

    payload = {"campaign": approved.ref, **result.to_json()}
    emit(args, payload, table)
    if (alarm is not None or result.was_in_alarm) and args.verbosity < 0 and not args.json:
        print(f"clearance: alarm at episode {alarm.episode if alarm else '?'}", file=sys.stderr)
    return EXIT_REJECT if alarm is not None or result.was_in_alarm else EXIT_APPROVE


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("monitor", help="watch an approved controller's field outcomes; exit 1 on the alarm that its "
                                       "capability dropped below p0 (a CUSUM designed for its false-alarm rate)")
    p.add_argument("campaign", metavar="LEDGER[:ID]", nargs="?", help="the approved campaign (newest if no :ID)")
    p.add_argument("--outcomes", default="-", metavar="FILE",
                   help="field outcomes, one episode a line, JSON Lines ({\"safe\": true}) or CSV with a safe column "
                        "(default -: standard input, read as it arrives)")
    p.add_argument("--arl", type=positive_float, default=1000.0,
                   help="required average run length to a false alarm, in episodes, at the in-control capability "
                        "(default 1000)")
    p.add_argument("--degraded", type=float_arg, default=None,
                   help="the degraded capability to detect fastest (default: in-control − 0.03)")
    p.add_argument("--in-control", type=float_arg, default=None,
                   help="the capability counted as fit (default: the campaign's p0, so false alarms are at most "
                        "this frequent for every approved capability)")
    p.add_argument("--p0", type=float_arg, default=None, help="with --design and no campaign: plan for this p0")
    p.add_argument("--design", action="store_true", help="print the design table (exact run lengths) and exit")
    p.add_argument("--state", default=None, help="the monitor's state file (default: LEDGER.monitor-ID.json)")
    p.add_argument("--reset", action="store_true", help="re-arm a monitor after an alarm (recorded in its state)")
    add_json_option(p)
    p.set_defaults(func=cmd_monitor)
