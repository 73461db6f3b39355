"""The ``clearance`` command-line tool.

Every command prints a readable table, or with ``--json`` one JSON object on stdout.
Errors are one line on stderr ("clearance: expected …, got …") and a documented exit
code, never a traceback:

====  =====================================================
code  meaning
====  =====================================================
0     approve (or success, for commands that do not decide)
1     reject (monitor: the alarm; verify: a check failed)
2     bad input
3     continue / undecided
4     runtime failure
====  =====================================================

One module per command family, each registering its parsers next to its handlers.
"""

from __future__ import annotations

import argparse
import errno
import re
import sys
from collections.abc import Sequence
from typing import NoReturn

from clearance import __version__
from clearance._format import escape_terminal
from clearance.cli import attest, design, domains, evidence, monitor, search, select, spec, stats, validate, zoo
from clearance.cli.output import flush_all, plain_warnings, silence
from clearance.errors import EXIT_BAD_INPUT, EXIT_RUNTIME_FAILURE, ClearanceError, expected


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


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="clearance", description="Bayesian deployment approval of learned controllers.")
    parser.add_argument("--version", action="version", version=f"clearance {__version__}")
    talk = parser.add_mutually_exclusive_group()
    talk.add_argument("-q", "--quiet", dest="verbosity", action="store_const", const=-1, default=0,
                      help="no progress and no tables (a deciding command still prints its verdict; exit codes "
                           "unchanged)")
    talk.add_argument("-v", "--verbose", dest="verbosity", action="store_const", const=1,
                      help="also say on stderr what runs: the controller's identity, inputs, ledger")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for family in (stats, design, validate, search, select, evidence, monitor, attest, zoo, domains, spec):
        family.register(sub)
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
    plain_warnings()
    try:
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help()
            return EXIT_BAD_INPUT
        try:
            code = int(args.func(args))
            flush_all()  # a reader that closed the pipe changes nothing: the code is the decision's
        except SystemExit as exc:  # nothing but argparse may end the gate through SystemExit
            print(f"clearance: expected the command to finish, got a SystemExit({exc.code!r}); no decision",
                  file=sys.stderr)
            return EXIT_RUNTIME_FAILURE
        return code
    except _UsageError as exc:
        print(escape_terminal(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except ClearanceError as exc:
        print(f"clearance: {escape_terminal(exc)}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        what = f" ({exc})" if str(exc) else ""
        print(f"clearance: interrupted{what}: finished rollouts are in the ledger (status interrupted); run the same "
              "command with --resume to continue", file=sys.stderr)
        return EXIT_RUNTIME_FAILURE
    except BrokenPipeError:  # a write outside cli/output.py met a closed reader: no decision was printed
        silence(sys.stdout)
        return EXIT_RUNTIME_FAILURE
    except OSError as exc:
        if exc.errno not in _BAD_PATHS:
            return _internal_error(exc)
        print(f"clearance: {escape_terminal(expected('a path the system can open', _short(exc)))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # a bug, not bad input: still one line, and never a passing exit code
        return _internal_error(exc)


#: A path named on the command line that no file can have: bad input wherever it is opened.
_BAD_PATHS = (errno.ENAMETOOLONG, errno.ELOOP)


def _short(exc: OSError) -> str:
    name = str(exc.filename or "")
    return f"{name if len(name) <= 120 else name[:60] + '…' + name[-40:]} ({exc.strerror})"


def _internal_error(exc: BaseException) -> int:
    import os

    if os.environ.get("CLEARANCE_DEBUG"):
        raise exc
    text = str(exc)
    text = text if len(text) <= 500 else text[:400] + "…"
    print(f"clearance: {escape_terminal(f'internal error ({exc.__class__.__name__}: {text})')}; rerun with "
          "CLEARANCE_DEBUG=1 for the traceback", file=sys.stderr)
    return EXIT_RUNTIME_FAILURE


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
