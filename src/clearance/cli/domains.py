"""``clearance domains``: the domains clearance finds, optionally checked against the protocol."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from clearance.cli.common import add_json_option, console, emit, positive_float
from clearance.errors import ConfigError, expected


def cmd_domains(args: argparse.Namespace) -> int:
    from clearance.domains import check_domain, get_domain, list_domains
    from clearance.domains.base import action_space_of, end_reasons_of
    from clearance.domains.nuisance import nuisance_components_of
    from clearance.domains.probed import check_in_child, is_probed
    from clearance.domains.registry import entry_point_domains

    if args.name and args.domain and args.name != args.domain:
        raise ConfigError(expected("one domain to describe", f"{args.name!r} and --domain {args.domain!r}"))
    named = args.name or args.domain
    names = [named] if named else list_domains()
    plugins = entry_point_domains()
    rows: list[dict[str, Any]] = []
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
                     "end_reasons": {k: {"meaning": r.meaning, "truncated": r.truncated}
                                     for k, r in (end_reasons_of(d) or {}).items()} or None,
                     "parameters": {k: r.description for k, r in d.parameter_ranges().items()},
                     "nuisance": [c.describe() for c in nuisance_components_of(d)] or None})

    def table() -> None:
        from rich.table import Table

        t = Table(title="domains (`clearance domains NAME` describes one: its quantities and parameters)")
        for col in ("domain", "from", "presets", "controllers", "default spec (all must hold)"):
            t.add_column(col)
        for r in rows:
            t.add_row(r["name"] + (" ✓" if r["checked"] else ""), r["source"], ", ".join(r["presets"]),
                      _names(r["controllers"]), "; ".join(r["spec"]))
        console().print(t)
        if named:
            _describe(rows[0])

    emit(args, {"domains": rows}, table)
    return 0


def _names(names: list[str], most: int = 6) -> str:
    """A list of names, shortened when long (the calibration domain has a hundred candidates)."""
    return ", ".join(names) if len(names) <= most else f"{', '.join(names[:most])}, … ({len(names)} in all)"


def _describe(row: dict[str, Any]) -> None:
    """One domain in full: what a spec may name, what a conditions file may set, its action space."""
    from rich.table import Table

    out = console()
    if row["description"]:
        out.print(row["description"])
    out.print(f"action space: {row['action_space'] or 'Box (action_dim of the domain)'}")
    params = Table(title="condition parameters (a conditions TOML's keys; quote a key that holds a dot)")
    params.add_column("parameter")
    params.add_column("what it sets")
    for k, d in row["parameters"].items():
        params.add_row(k, d)
    out.print(params)
    if row["end_reasons"]:
        ends = Table(title="end reasons (a row's end_reason; truncated: a limit ended it, not the task)")
        for col in ("end reason", "truncated", "meaning"):
            ends.add_column(col)
        for k, r in row["end_reasons"].items():
            ends.add_row(k, "yes" if r["truncated"] else "", r["meaning"])
        out.print(ends)
    else:
        out.print("end reasons: not declared (the simulator's words are recorded as given)")
    if row["nuisance"]:
        noise = Table(title="nuisance (a rollout's draws that are not ζ, from its seeds; movable: "
                            "estimate --method sis-ce and falsify --move-nuisance move it)")
        for col in ("component", "law", "drawn", "from", "movable"):
            noise.add_column(col)
        for c in row["nuisance"]:
            noise.add_row(c["name"], c["law"], c["drawn"], c["stream"], "yes" if c["movable"] else "")
        out.print(noise)
    out.print("outcome quantities (what a spec's `quantity` may name):")
    out.print("  " + ", ".join(row["outcome_quantities"]), soft_wrap=False)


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
    p.add_argument("name", nargs="?", metavar="NAME",
                   help="describe this domain only (built-in, gym:ENV_ID or module:factory): its quantities, "
                        "condition parameters and action space")
    p.add_argument("--domain", help="the same as NAME")
    p.add_argument("--check", action="store_true",
                   help="check each domain against the protocol (check_domain: presets, controllers, "
                        "a short episode per preset, twice with the same seeds)")
    p.add_argument("--timeout", type=positive_float, default=120.0, metavar="SECONDS",
                   help="a plug-in domain's check (run in a child process) that takes longer is stopped: "
                        "exit 2 (default 120)")
    add_json_option(p)
    p.set_defaults(func=cmd_domains)
