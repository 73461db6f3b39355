"""Commands that read a ledger: ledger (list, export), report, audit, replay."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from clearance.cli.common import (
    add_json_option,
    bounded_int,
    check_output_beside_ledger,
    console,
    emit,
    escape,
    fmt_prob,
    int_arg,
    workers_arg,
)
from clearance.errors import EXIT_RUNTIME_FAILURE, ClearanceError, InvalidInputError, expected
from clearance.evidence.store import existing_ledger


def cmd_ledger(args: argparse.Namespace) -> int:
    from clearance.evidence import Ledger, export_campaign

    path = existing_ledger(args.ledger)
    if args.export:
        check_output_beside_ledger(Path(args.export), path, args.force, "export")
    with Ledger(path, create=False, readonly=True) as ledger:
        if args.export:  # one campaign: only its chain is verified (a study's ledger holds hundreds)
            campaign = ledger.campaign(args.campaign)
            out = export_campaign(ledger, campaign.id, args.export)
            payload: dict[str, Any] = {"exported": str(out), "campaign_id": campaign.id,
                                       "rollouts": ledger.count(campaign.id)}
            emit(args, payload, lambda: console().print(f"campaign {campaign.id}: {payload['rollouts']} rollouts → {out}"))
            return 0
        rows: list[dict[str, Any]] = [{"id": c.id, "controller": c.controller_name, "conditions": c.conditions.get("name"),
                 "mode": c.mode, "seed": c.master_seed, "status": c.status, "decision": c.decision,
                 "stopping_time": c.stopping_time, "rollouts": ledger.count(c.id), "created_at": c.created_at,
                 "keyed": c.keyed, "stopped_on_regimes": _regimes_of(c)}
                for c in ledger.campaigns()]

    def table() -> None:
        from rich.table import Table

        t = Table(title=str(path))
        for col in ("id", "controller", "conditions", "mode", "seed", "status", "decision", "N_π", "rollouts", "key"):
            t.add_column(col)
        for r in rows:
            mode = r["mode"] if r["stopped_on_regimes"] is None else f"{r['mode']} on {escape(r['stopped_on_regimes'])}"
            t.add_row(str(r["id"]), escape(r["controller"]), escape(str(r["conditions"])), mode, str(r["seed"]),
                      r["status"], str(r["decision"] or "—"), str(r["stopping_time"] or "—"), str(r["rollouts"]),
                      r["keyed"])
        console().print(t)

    emit(args, {"ledger": str(path), "campaigns": rows}, table)
    return 0


def _regimes_of(c: Any) -> str | None:
    """The split a campaign stopped on (``validate --regimes``, sequential), or None; a record the
    ledger cannot read as one is shown as None here (every read of its rows refuses it)."""
    try:
        stopping = c.regime_stopping
    except ClearanceError:
        return None
    return None if stopping is None else stopping.split


def cmd_report(args: argparse.Namespace) -> int:
    from clearance.report.html import check_reportable, write_report

    ledger = existing_ledger(args.ledger)
    check_output_beside_ledger(Path(args.out), ledger, args.force, "report")
    if args.regimes:
        from clearance.runs.regimes import parse_regimes

        parse_regimes(args.regimes)  # refused before the stills replay
    check_reportable(ledger, args.campaign)  # a forged audit record too: nothing replayed for a refusal
    from clearance.runs.stills import failure_stills

    pictures = failure_stills(ledger, args.campaign, args.stills)
    out = write_report(ledger, args.out, args.campaign, stills=pictures, regimes=args.regimes)
    emit(args, {"report": str(out)}, lambda: console().print(f"report → {out}"))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from clearance.evidence.refs import CampaignRef
    from clearance.study.compare import compare_campaigns

    refs = [CampaignRef.parse(text) for text in args.ledgers]
    if args.out:
        for ref in refs:
            check_output_beside_ledger(Path(args.out), ref.ledger, args.force, "compare page")
    rows = compare_campaigns(refs)
    out = None
    if args.out:
        from clearance.report.compare import write_compare

        out = str(write_compare(rows, args.out))

    def table() -> None:
        from rich.table import Table

        t = Table(title=f"{len(rows)} campaigns (ranked by P(p ≥ p0), then P(best), then the posterior mean)")
        for col in ("rank", "controller", "campaign", "decision", "S / n", "posterior mean", "P(p ≥ p0)", "P(best)"):
            t.add_column(col)
        for r in rows:
            if not r["evidence"]:
                t.add_row("—", escape(r["controller"]), escape(f"{r['ledger']}:{r['campaign_id']}"),
                          f"{r['mode']} search", f"{r['failures']} failed / {r['rollouts']}", "not evidence", "—", "—")
                continue
            t.add_row(str(r["rank"]), escape(r["controller"]), escape(f"{r['ledger']}:{r['campaign_id']}"),
                      r["decision"].upper() + (" (unverified)" if r["status"] == "unverified" else ""),
                      f"{r['successes']} / {r['trials']}", f"{r['posterior_mean']:.4f}",
                      fmt_prob(r["approval_probability"]), fmt_prob(r["probability_best"]))
        console().print(t)
        if out:
            console().print(f"compare page → {escape(out)}")

    emit(args, {"campaigns": rows, "out": out}, table)
    return 0


def cmd_audit(args: argparse.Namespace) -> int:
    from clearance.audit import DEFAULT_SAMPLE, audit_ledger

    sample = None if args.all else (args.sample if args.sample is not None else DEFAULT_SAMPLE)
    result = audit_ledger(args.ledger, campaign_id=args.campaign, sample=sample, seed=args.seed,
                          workers=args.workers, trust_model_code=args.trust_model_code,
                          named=_named(args), trust_ledger_code=args.trust_ledger_code)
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


def _named(args: argparse.Namespace) -> list[str]:
    return [n for n in (args.domain, args.controller) if n]


def add_ledger_code_options(p: argparse.ArgumentParser) -> None:
    """What ``audit`` and ``replay`` may import of what a ledger names: only what the user names too."""
    p.add_argument("--domain", help="the module:factory domain the ledger names, to allow importing it")
    p.add_argument("--controller", help="the module:callable (or ONNX, or unpickled) controller the ledger names, "
                                        "to allow importing it")
    p.add_argument("--trust-ledger-code", action="store_true",
                   help="import whatever module the ledger names (a ledger is data: only for your own)")


def cmd_replay(args: argparse.Namespace) -> int:
    from clearance.replay import replay_rollout, save_gif

    ledger = existing_ledger(args.ledger)
    if args.index < 0:
        raise InvalidInputError(expected("a rollout index ≥ 0", args.index))
    if args.out:
        check_output_beside_ledger(Path(args.out), ledger, args.force, "animation")
    rep = replay_rollout(ledger, args.index, args.campaign, every=args.every,
                         trust_model_code=args.trust_model_code, named=_named(args),
                         trust_ledger_code=args.trust_ledger_code)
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


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("ledger", help="list a ledger's campaigns, or export one to CSV / JSON")
    p.add_argument("ledger")
    p.add_argument("--campaign", type=int_arg, help="campaign id (default: the last)")
    p.add_argument("--export", help="write the campaign's rollouts to OUT.csv, .json, .jsonl or .parquet (pyarrow)")
    p.add_argument("--force", action="store_true", help="replace an existing --export file (never a ledger)")
    add_json_option(p)
    p.set_defaults(func=cmd_ledger)

    p = sub.add_parser("report", help="one self-contained HTML report of a campaign")
    p.add_argument("ledger")
    p.add_argument("--campaign", type=int_arg, help="campaign id (default: the last)")
    p.add_argument("--out", required=True, help="report.html")
    p.add_argument("--stills", type=bounded_int(0, 100), default=3,
                   help="replay the first N failed rollouts for a still of each (default 3; 0: none; never for "
                        "controllers that run user code)")
    p.add_argument("--regimes", metavar="PARAM:EDGES|scenarios", default=None,
                   help="add each regime's posterior (bins of a condition parameter, or the scenarios of a mixture G) "
                        "beside the pooled one, and the regime that blocks approval")
    p.add_argument("--force", action="store_true", help="replace an existing --out file (never a ledger)")
    add_json_option(p)
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("compare", help="several campaigns side by side: decisions, posteriors, P(p ≥ p0), P(best)")
    p.add_argument("ledgers", nargs="+", metavar="LEDGER[:ID]", help="a ledger (every campaign in it) or LEDGER:ID")
    p.add_argument("--out", help="also write compare.html (self-contained)")
    p.add_argument("--force", action="store_true", help="replace an existing --out file (never a ledger)")
    add_json_option(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("audit", help="re-simulate recorded rollouts from their seeds and compare every field bitwise")
    p.add_argument("ledger")
    p.add_argument("--campaign", type=int_arg, help="campaign id (default: the last)")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--sample", type=int_arg, help="rows drawn at random (default 20)")
    how.add_argument("--all", action="store_true", help="every row")
    p.add_argument("--seed", type=int_arg, help="seed of the row draw (default: fresh OS entropy)")
    p.add_argument("--workers", type=workers_arg, default=None, help="worker processes (default: all cores)")
    p.add_argument("--trust-model-code", action="store_true", help="as the campaign was run")
    add_ledger_code_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_audit)

    p = sub.add_parser("replay", help="re-run one rollout from its seed, check it, save an animation")
    p.add_argument("ledger")
    p.add_argument("--index", type=int_arg, required=True)
    p.add_argument("--campaign", type=int_arg)
    p.add_argument("--out", help="rollout.gif")
    p.add_argument("--force", action="store_true", help="replace an existing --out file (never a ledger)")
    p.add_argument("--every", type=bounded_int(1), default=2, help="keep a frame every N steps (default 2)")
    p.add_argument("--trust-model-code", action="store_true")
    add_ledger_code_options(p)
    add_json_option(p)
    p.set_defaults(func=cmd_replay)
