"""Run a function of user code in a forked child and read back only its JSON answer.

The deciding process never runs code it did not write (DESIGN, Processes): loading a
``module:callable`` controller, a plug-in domain's factory, its ``presets()`` or its
``resolve_conditions`` happen here, in a child that

- closes every descriptor it inherited (a ledger, pipes) before the code runs, points its
  stdout at stderr (``--json`` stays one object), and dies with its parent;
- answers with JSON on a pipe, at most ``MAX_ANSWER`` bytes, never a pickle (unpickling
  what user code wrote would run its code here);
- has ``timeout`` seconds to answer: a hang is killed, an exit (``os._exit(0)`` included)
  is the child's, and both come back as one error line.

A :class:`ClearanceError` raised in the child is raised again here, with its class and
message; anything else becomes ``error_class`` ("expected …, got …").
"""

from __future__ import annotations

import json
import os
import select
import signal
import time
from collections.abc import Callable
from typing import Any

import clearance.errors as errors
from clearance.errors import ClearanceError, expected

#: The most a child's JSON answer may hold.
MAX_ANSWER = 1 << 22


def die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (a killed campaign leaves no orphans)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, 9)  # PR_SET_PDEATHSIG, SIGKILL
    except (OSError, AttributeError):  # not Linux: workers also check getppid
        pass


def harden() -> None:
    """Make this process non-dumpable: a same-user process can then neither ptrace it nor
    read or write its memory through /proc (Linux; elsewhere a no-op)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(4, 0)  # PR_SET_DUMPABLE, 0
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


def close_inherited(keep: set[int]) -> None:
    """Close every inherited descriptor but ``keep`` (and 0–2): whatever pipes, queues or
    files the parent holds (a ledger, a result queue) are out of the child's reach."""
    names = os.listdir("/proc/self/fd") if os.path.isdir("/proc/self/fd") else map(str, range(3, 1024))
    for fd in map(int, names):
        if fd > 2 and fd not in keep:
            try:
                os.close(fd)
            except OSError:
                pass


def stdout_to_stderr() -> None:
    """Point this process's stdout (the descriptor and ``sys.stdout``) at stderr."""
    import sys

    sys.stdout.flush()
    os.dup2(2, 1)
    sys.stdout = sys.stderr


def run_in_child(fn: Callable[..., Any], *args: Any, what: str, timeout: float,
                 error_class: type[ClearanceError] = errors.ConfigError) -> Any:
    """``fn(*args)`` in a forked child; its JSON-able result, or its error raised here."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        os.close(read_end)
        _child(write_end, fn, args, what)
    os.close(write_end)
    data: bytes | None = None
    try:
        data = _read_all(read_end, timeout)
    finally:
        os.close(read_end)
        status = reap(pid, grace=2.0 if data is not None else 0.0)
    if data is None:
        raise error_class(expected(f"{what} within {timeout:g} s", "no answer (its process was killed)"))
    try:
        answer = json.loads(data) if data else None
    except (ValueError, RecursionError):
        answer = None
    if not (isinstance(answer, list) and answer and answer[0] in ("ok", "error")):
        raise error_class(expected(what, f"its process ended ({status}) without an answer" if not data
                                   else "an answer that is not the protocol's"))
    if answer[0] == "ok" and len(answer) == 2:
        return answer[1]
    cls = getattr(errors, str(answer[1]) if len(answer) > 1 else "", error_class)
    if not (isinstance(cls, type) and issubclass(cls, ClearanceError)):
        cls = error_class
    raise cls(str(answer[2] if len(answer) > 2 else answer)[:2000])


def _child(fd: int, fn: Callable[..., Any], args: tuple, what: str) -> None:
    try:
        die_with_parent()
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        close_inherited({fd})
        stdout_to_stderr()
        try:
            answer: list[Any] = ["ok", fn(*args)]
        except ClearanceError as exc:
            answer = ["error", type(exc).__name__, str(exc)]
        except BaseException as exc:  # noqa: BLE001 - anything user code raises, SystemExit included
            answer = ["error", "", expected(what, f"{exc.__class__.__name__}: {exc}"[:300])]
        data = json.dumps(answer).encode()
        while data:
            data = data[os.write(fd, data):]
    finally:
        os._exit(0)


def _read_all(fd: int, timeout: float) -> bytes | None:
    """Everything written on ``fd`` until EOF; None when ``timeout`` passes first or it is too long."""
    poller = select.poll()
    poller.register(fd, select.POLLIN)
    deadline, out = time.monotonic() + timeout, b""
    while True:
        left = deadline - time.monotonic()
        if left <= 0 or not poller.poll(left * 1000):
            return None
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            return out
        out += chunk
        if len(out) > MAX_ANSWER:
            return None


def reap(pid: int, grace: float) -> str:
    """Wait for ``pid`` (SIGKILL once ``grace`` seconds pass); how it ended, in words."""
    deadline = time.monotonic() + grace
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() >= deadline:
            os.kill(pid, signal.SIGKILL)
            _, status = os.waitpid(pid, 0)
            break
        time.sleep(0.005)
    if os.WIFSIGNALED(status):
        return f"killed by signal {os.WTERMSIG(status)}"
    return f"exit code {os.WEXITSTATUS(status)}"
