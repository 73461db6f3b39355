"""``clearance spec check SPEC --domain D``: the constraints of a spec that cannot decide on a domain."""

from __future__ import annotations

import argparse
from dataclasses import asdict

from clearance.cli.common import add_json_option, console, emit


def cmd_spec_check(args: argparse.Namespace) -> int:
    from clearance.runs.inputs import resolve_domain, resolve_spec, spec_problems

    domain, ref = resolve_domain(args.domain)
    spec = resolve_spec(domain, args.spec)
    problems = spec_problems(domain, spec)
    payload = {"spec": spec.name, "domain": ref, "constraints": len(spec.constraints),
               "problems": [asdict(p) for p in problems]}

    def table() -> None:
        out = console()
        for p in problems:
            out.print(f"[bold]{p.problem.upper()}[/]  {p.line()}", markup=True, highlight=False)
        if not problems:
            out.print(f"OK  every constraint of {spec.name} can pass and can fail on {ref} "
                      f"(as far as its quantities' ranges tell)", highlight=False)

    emit(args, payload, table)
    return 1 if problems else 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("spec", help="check a safety spec against a domain")
    spec_sub = p.add_subparsers(dest="spec_command", metavar="SUBCOMMAND", required=True)
    check = spec_sub.add_parser("check", help="the constraints that cannot fail or cannot pass on the domain "
                                             "(a bound outside the range its quantity can take): exit 1 when any")
    check.add_argument("spec", metavar="SPEC", help="a spec TOML file")
    check.add_argument("--domain", default=None,
                       help="the domain (built-in, gym:ENV_ID or module:factory; default: the lander)")
    add_json_option(check)
    check.set_defaults(func=cmd_spec_check)
