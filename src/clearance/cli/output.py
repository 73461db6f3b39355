"""Where the CLI writes, and what a closed pipe does to it: nothing to the exit code.

``clearance validate … | head -1`` closes standard output after the first line. The verdict
is committed before anything is printed, and the exit code is the decision's, so a reader
that stops reading must not turn an APPROVE into a runtime failure: a write that meets a closed
stream silences that stream for the rest of the command (it is pointed at ``/dev/null``, as
Python's own documentation advises for SIGPIPE) and the command goes on to its exit code.
Standard error gets the same treatment, for ``2>&1 | head``.

Without a terminal (a CI log, a file, a pipe) rich would cut tables at 80 columns
(``expert-heuris…``); there, lines are as long as their content unless ``COLUMNS`` says otherwise.
"""

from __future__ import annotations

import os
import sys
from typing import IO, TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console

#: The width of a console that writes where no terminal sets one (long enough for any name).
UNBOUNDED_WIDTH = 10_000


def silence(stream: IO[str]) -> None:
    """Point ``stream``'s file descriptor at /dev/null: later writes and the exit-time flush succeed."""
    try:
        fd = stream.fileno()
    except (OSError, ValueError, AttributeError):  # a test's capture object has no descriptor
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


def write(stream: IO[str], text: str) -> None:
    """``text`` on ``stream``, flushed; a closed reader silences the stream instead of failing."""
    try:
        stream.write(text)
        stream.flush()
    except BrokenPipeError:
        silence(stream)


def flush_all() -> None:
    """At the command's end: anything still buffered, with the same rule for a closed reader."""
    for stream in (sys.stdout, sys.stderr):
        write(stream, "")


def make_console(*, stderr: bool = False) -> Console:
    from rich.console import Console

    class GateConsole(Console):
        def on_broken_pipe(self) -> None:  # rich's default raises SystemExit(1): never the gate's code
            self.quiet = True
            silence(self.file)

    stream = sys.stderr if stderr else sys.stdout
    try:
        terminal = stream.isatty()
    except (ValueError, AttributeError):
        terminal = False
    width = None if terminal or os.environ.get("COLUMNS") else UNBOUNDED_WIDTH
    return GateConsole(stderr=stderr, highlight=False, width=width)


#: An ANSI control sequence (colour, cursor): what a library's warning puts in a log file.
_ANSI = __import__("re").compile(r"\x1b\[[0-9;?]*[ -/]*[@-~]")


def plain_warnings() -> None:
    """Off a terminal, warnings are printed without the colour codes a library put in them
    (Gymnasium's ``logger.warn`` colours every message yellow): a CI log reads as text. Set
    before any worker forks, so theirs are plain too."""
    import warnings

    if _is_tty(sys.stderr) or getattr(warnings.formatwarning, "plain", False):
        return
    original = warnings.formatwarning

    def formatwarning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                      line: str | None = None) -> str:
        return _ANSI.sub("", original(message, category, filename, lineno, line))

    formatwarning.plain = True  # type: ignore[attr-defined]  # set once a process
    warnings.formatwarning = formatwarning


def _is_tty(stream: IO[str]) -> bool:
    try:
        return stream.isatty()
    except (ValueError, AttributeError):
        return False
