"""What every command shares: exit codes, argument types, rule options, output, file checks."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clearance._format import fmt_prob as fmt_prob  # re-exported to the command modules
from clearance._json import SCHEMA_VERSION, json_default
from clearance.errors import (
    EXIT_APPROVE,
    EXIT_CONTINUE,
    EXIT_REJECT,
    InvalidInputError,
    RuntimeFailure,
    expected,
)

if TYPE_CHECKING:
    from rich.console import Console

    from clearance.stats import DecisionRule, PosteriorRule


DECISION_EXIT = {"approve": EXIT_APPROVE, "reject": EXIT_REJECT, "continue": EXIT_CONTINUE}


def float_arg(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(expected("a number", text)) from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(expected("a finite number", text))
    return value


def positive_float(text: str) -> float:
    value = float_arg(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(expected("a number > 0", text))
    return value


def int_arg(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(expected("an integer", text)) from None


def bounded_int(least: int, most: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer in least … most (most None: no upper bound), refused in one
    line otherwise (``--workers 0``, ``--batch-size 1000000000``)."""
    what = f"an integer ≥ {least}" if most is None else f"an integer in {least} … {most}"

    def parse(text: str) -> int:
        value = int_arg(text)
        if value < least or (most is not None and value > most):
            raise argparse.ArgumentTypeError(expected(what, text))
        return value

    parse.__name__ = "integer"  # argparse names the type in its own messages
    return parse


def workers_arg(text: str) -> int:
    """``--workers``: 1 … MAX_WORKERS (``rollout/limits.py``)."""
    from clearance.rollout.limits import MAX_WORKERS

    return bounded_int(1, MAX_WORKERS)(text)


def batch_size_arg(text: str) -> int:
    """``--batch-size``: 1 … MAX_BATCH_SIZE (``rollout/limits.py``)."""
    from clearance.rollout.limits import MAX_BATCH_SIZE

    return bounded_int(1, MAX_BATCH_SIZE)(text)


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
    from clearance._files import read_input_text

    return read_input_text(path, what)


#: The paper's tab:validation_parameters: what an option left out means.
#: The rule options, each a parameter of ``BayesianRule`` (whose defaults, the paper's, are theirs).
RULE_OPTIONS = ("p0", "tau_accept", "tau_reject", "min_rollouts", "max_rollouts", "prior_alpha", "prior_beta")


def rule_default(key: str) -> Any:
    """The default of rule option ``key``: ``BayesianRule``'s own (one place for the paper's values)."""
    from clearance.stats import BayesianRule

    return BayesianRule().describe()[key]


def add_quiet_option(parser: argparse.ArgumentParser) -> None:
    """``-q`` after the command is the global ``-q`` (one option, one meaning: ``args.verbosity``)."""
    parser.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=-1, default=argparse.SUPPRESS,
                        help="as the global -q: no progress and no chatter (a verdict is still printed)")


def add_rule_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("decision rule (defaults: the paper's tab:validation_parameters)")
    g.add_argument("--rule-file", help="a rule TOML (as `clearance design --out` writes); "
                                       "replaces the options below")
    g.add_argument("--p0", type=float_arg, help="required capability p0 (default 0.95)")
    g.add_argument("--tau-accept", type=float_arg, help="approve when q_n ≥ τ_A (default 0.95)")
    g.add_argument("--tau-reject", type=float_arg, help="reject when q_n ≤ τ_R (default 0.05)")
    g.add_argument("--min-rollouts", type=int_arg, help="N_min: no decision before (default 30)")
    g.add_argument("--max-rollouts", type=int_arg, help="N_max: horizon (default 100)")
    g.add_argument("--prior-alpha", type=float_arg, help="Beta prior α0 (default 1)")
    g.add_argument("--prior-beta", type=float_arg, help="Beta prior β0 (default 1)")


def add_json_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def rule_option(args: argparse.Namespace, key: str) -> Any:
    """A rule option as given, else the paper's default."""
    value = getattr(args, key, None)
    return rule_default(key) if value is None else value


def given_rule_options(args: argparse.Namespace) -> list[str]:
    return [f"--{k.replace('_', '-')}" for k in RULE_OPTIONS if getattr(args, k, None) is not None]


def rule_file_rule(args: argparse.Namespace) -> DecisionRule | None:
    """The rule of ``--rule-file``, or None; refuses rule options given beside it."""
    path = getattr(args, "rule_file", None)
    if path is None:
        return None
    given = given_rule_options(args)
    if given:
        raise InvalidInputError(expected(f"either --rule-file or {given[0]}", "both"))
    from clearance.rulefile import load_rule_file

    return load_rule_file(path)[0]


def posterior_rule_from_args(args: argparse.Namespace) -> PosteriorRule:
    """The paper's rule from the options, or the rule of ``--rule-file`` if it reports q_n
    (a bayes rule or a boundary table): the rules a campaign and the posterior commands use."""
    from clearance.stats import BayesianRule, BetaPrior, PosteriorRule, capped_min_rollouts

    from_file = rule_file_rule(args)
    if from_file is not None:
        if not isinstance(from_file, PosteriorRule):
            raise InvalidInputError(expected("a bayes or boundary rule file for this command", from_file.name))
        return from_file
    n_max = rule_option(args, "max_rollouts")
    n_min = capped_min_rollouts(getattr(args, "min_rollouts", None), int(rule_default("min_rollouts")), n_max)
    return BayesianRule(
        p0=rule_option(args, "p0"),
        tau_accept=rule_option(args, "tau_accept"),
        tau_reject=rule_option(args, "tau_reject"),
        prior=BetaPrior(rule_option(args, "prior_alpha"), rule_option(args, "prior_beta")),
        min_rollouts=n_min,
        max_rollouts=n_max,
    )


def rule_from_args(args: argparse.Namespace) -> DecisionRule:
    """The rule ``--rule NAME`` with only the options that rule uses (the others are not checked
    against it: ``--rule sprt --max-rollouts 10`` does not meet the Bayesian N_min of 30)."""
    from clearance.stats import ClopperPearsonRule, EmpiricalRule, SPRTRule, SuccessRunRule

    name = getattr(args, "rule", "bayes")
    from_file = rule_file_rule(args)
    if from_file is not None:
        return from_file
    if name == "bayes":
        return posterior_rule_from_args(args)
    p0, n_max = rule_option(args, "p0"), rule_option(args, "max_rollouts")
    unused = [o for o in given_rule_options(args) if o not in RULE_OPTIONS_USED[name]]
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


def versioned(args: argparse.Namespace, payload: dict[str, Any]) -> dict[str, Any]:
    """``payload`` with the keys every --json object starts with: schema_version and command."""
    return {"schema_version": SCHEMA_VERSION, "command": getattr(args, "command", None), **payload}


def emit(args: argparse.Namespace, payload: dict[str, Any], table: Callable[[], None]) -> None:
    if getattr(args, "json", False):
        from clearance.cli.output import write

        write(sys.stdout, json.dumps(versioned(args, payload), indent=2, default=json_default) + "\n")
    elif getattr(args, "verbosity", 0) >= 0 or getattr(args, "command", None) in DECIDING:
        table()


#: Commands whose verdict is their output: ``-q`` keeps their table (it silences progress and chatter).
DECIDING = ("validate", "demo")


def escape(text: str) -> str:
    """User text (names, paths, reprs) printed through rich without being read as markup."""
    from rich.markup import escape as rich_escape

    from clearance._format import escape_terminal

    return rich_escape(escape_terminal(text))


def console() -> Console:
    from clearance.cli.output import make_console

    return make_console()


def decision_style(decision: str) -> str:
    return {"approve": "bold green", "reject": "bold red"}.get(decision, "bold yellow")


def check_output_beside_ledger(out: Path, ledger: Path, force: bool, what: str) -> None:
    """An output never lands on evidence: not the ledger (nor its -wal/-shm/.lock), and not
    an existing file without --force; checked before any work."""
    real = ledger.resolve()
    if out.resolve() in {real, *(real.with_name(real.name + s) for s in ("-wal", "-shm", ".lock"))}:
        raise InvalidInputError(expected(f"a {what} path other than the ledger", str(out)))
    if out.exists() and out.is_file() and is_ledger(out):
        raise InvalidInputError(expected(f"a {what} path that is not a ledger", str(out)))
    check_new_output(out, force, what)


def is_ledger(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(16) == b"SQLite format 3\x00"
    except OSError:
        return False


def check_new_output(path: Path, force: bool, what: str) -> None:
    """The output policy, checked before any work: the directory exists, a ledger is never
    written over (not even with --force, not through a symlink or a second hard link), and an
    existing file is replaced only with --force."""
    if path.is_dir():
        raise InvalidInputError(expected(f"a file path for the {what}", f"the directory {path}"))
    if path.exists() and not path.is_file():
        # A FIFO would hang the command (no reader); a device node would be replaced by the atomic rename.
        raise InvalidInputError(expected(f"a regular file path for the {what}", f"{path} ({_file_kind(path)})"))
    if path.exists() and is_ledger(path):
        raise InvalidInputError(expected(f"a {what} path that is not a ledger", str(path)))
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


def _file_kind(path: Path) -> str:
    import stat

    mode = path.stat().st_mode
    return ("a FIFO" if stat.S_ISFIFO(mode) else "a character device" if stat.S_ISCHR(mode) else
            "a block device" if stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")


def write_json_atomically(path: Path, payload: dict[str, Any]) -> None:
    """``--json-out``: the verdict object written whole or not at all (write, fsync, rename)."""
    from clearance._files import write_text_atomically

    try:
        write_text_atomically(path, json.dumps(payload, indent=2, default=json_default) + "\n")
    except OSError as exc:
        raise RuntimeFailure(expected(f"a writable --json-out {path}", exc.__class__.__name__)) from None


def console_err() -> Console:
    from clearance.cli.output import make_console

    return make_console(stderr=True)
