"""``clearance domains``: the domains clearance finds, optionally checked against the protocol."""

from __future__ import annotations

import argparse
from typing import Any
import sys

from clearance.cli.common import add_json_option, console, emit, positive_float


def cmd_domains(args: argparse.Namespace) -> int:
    from clearance.domains import check_domain, get_domain, list_domains
    from clearance.domains.base import action_space_of
    from clearance.domains.probed import check_in_child, is_probed
    from clearance.domains.registry import entry_point_domains

    names = list_domains() + ([args.domain] if args.domain and args.domain not in list_domains() else [])
    plugins = entry_point_domains()
    rows = []
    for name in names:
        d = get_domain(name)
        if args.check and is_probed(d):
            check_in_child(name, args.timeout)  # its code, its hangs and its exits stay in a child
        elif args.check:
            check_domain(d)
        doc = [getattr(d, "description", "")] if is_probed(d) else (
            type(d).__doc__ or sys.modules[type(d).__module__].__doc__ or "").strip().splitlines()
        source = (f"entry point {plugins[name].value}" if name in plugins else "gymnasium" if name.startswith("gym:")
                  else "module" if ":" in name else "built-in")
        rows.append({"name": name, "source": source, "checked": bool(args.check),
                     "description": doc[0] if doc else "", "presets": sorted(d.presets()),
                     "outcome_quantities": list(d.outcome_quantities),
                     "controllers": sorted(d.builtin_controllers()),
                     "spec": _default_spec_text(d),
                     "action_space": (space.describe() if (space := action_space_of(d)) else None),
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


def _default_spec_text(d: Any) -> list[str]:
    """The default spec's constraints, or what to do when the domain has none (gym:ENV_ID)."""
    from clearance.errors import ConfigError

    try:
        return [c.text() for c in d.default_spec().constraints]
    except ConfigError:
        return ["none: give --spec FILE (any of the outcome quantities)"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add this family's commands (each parser beside its handler, above)."""
    p = sub.add_parser("domains", help="list the domains, their presets, controllers and default specs")
    p.add_argument("--domain", help="also describe this module:factory domain")
    p.add_argument("--check", action="store_true",
                   help="check each domain against the protocol (check_domain: presets, controllers, "
                        "a short episode per preset, twice with the same seeds)")
    p.add_argument("--timeout", type=positive_float, default=120.0, metavar="SECONDS",
                   help="a plug-in domain's check (run in a child process) that takes longer is stopped: "
                        "exit 2 (default 120)")
    add_json_option(p)
    p.set_defaults(func=cmd_domains)
