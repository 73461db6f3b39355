"""``clearance spec check SPEC --domain D`` (the constraints of a spec that cannot decide on a
domain) and ``clearance examples`` (the specs, conditions and policies shipped in the package)."""

from __future__ import annotations

import argparse
from dataclasses import asdict
from pathlib import Path

from clearance.cli.common import add_json_option, console, emit
from clearance.errors import InvalidInputError, expected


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


def cmd_examples(args: argparse.Namespace) -> int:
    from clearance._files import EXAMPLE_KINDS, EXAMPLE_PREFIX, demo_policies, examples

    rows = [{"kind": kind.removesuffix("s"), "name": f"{EXAMPLE_PREFIX}{name}", "path": str(path),
             "about": _about(path)} for kind in EXAMPLE_KINDS for name, path in examples(kind).items()]
    rows += [{"kind": "policy", "name": f"demo:{name}", "path": str(path), "about": "an exported PPO lander policy"}
             for name, path in demo_policies().items()]
    copied = _copy([Path(r["path"]) for r in rows if r["kind"] != "policy"], args.copy, args.force) if args.copy else []

    def table() -> None:
        out = console()
        for r in rows:
            out.print(f"{r['kind']:<10} {r['name']:<32} {r['about']}", highlight=False, markup=False)
        if copied:
            out.print(f"copied {len(copied)} files to {args.copy}", highlight=False, markup=False)

    emit(args, {"examples": rows, "copied": [str(c) for c in copied]}, table)
    return 0


def _about(path: Path) -> str:
    """A shipped file's first comment line: the domain it is for and what it says."""
    first = path.read_text().splitlines()[0] if path.stat().st_size else ""
    return first.lstrip("# ").strip()


def _copy(files: list[Path], folder: str, force: bool) -> list[Path]:
    """Copy ``files`` into ``folder`` (made if need be); an existing file is refused without
    ``--force``, before anything is copied."""
    import shutil

    target = Path(folder)
    if target.exists() and not target.is_dir():
        raise InvalidInputError(expected("a folder for --copy", f"{folder} (a file)"))
    clashes = [f.name for f in files if (target / f.name).exists()]
    if clashes and not force:
        raise InvalidInputError(expected("--copy into files that do not exist yet (or --force)",
                                         f"{len(clashes)} existing, e.g. {target / clashes[0]}"))
    target.mkdir(parents=True, exist_ok=True)
    return [Path(shutil.copyfile(f, target / f.name)) for f in files]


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
    p = sub.add_parser("examples", help="the example specs, conditions and policies shipped in the package, "
                                        "by the name --spec / --conditions / --controller take")
    p.add_argument("--copy", metavar="DIR", help="copy the example specs and conditions into DIR, to edit")
    p.add_argument("--force", action="store_true", help="let --copy replace files of the same name in DIR")
    add_json_option(p)
    p.set_defaults(func=cmd_examples)
