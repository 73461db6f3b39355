"""Run a function of user code in a forked child and read back only its JSON answer.

The deciding process never runs code it did not write (DESIGN, Processes): loading a
``module:callable`` controller, a plug-in domain's factory, its ``presets()`` or its
``resolve_conditions`` happen here, in a child that

- closes every descriptor it inherited (a ledger, pipes) before the code runs, points its
  stdout at stderr (``--json`` stays one object), and enters the box (``_box.py``: its own
  process group, ended with it; no write outside a scratch directory; no reach into this
  process);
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
from clearance import _box
from clearance._box import die_with_parent, harden
from clearance.errors import ClearanceError, expected

__all__ = ["box_isolation", "close_inherited", "die_with_parent", "end_group", "exit_status", "harden", "make_scratch", "reap",
           "remove_scratch", "run_in_child", "stdout_to_stderr"]

#: The most a child's JSON answer may hold.
MAX_ANSWER = 1 << 22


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
                 error_class: type[ClearanceError] = errors.ConfigError, writable: tuple[str, ...] = ()) -> Any:
    """``fn(*args)`` in a forked child; its JSON-able result, or its error raised here.
    ``writable``: directories the child may write besides its scratch (files it answers with)."""
    harden()  # before the fork: the child can then neither ptrace this process nor read it
    scratch = make_scratch()
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        os.close(read_end)
        _child(write_end, fn, args, what, scratch, writable)
    os.close(write_end)
    data: bytes | None = None
    try:
        data = _read_all(read_end, timeout)
    finally:
        os.close(read_end)
        status = reap(pid, grace=2.0 if data is not None else 0.0)
        remove_scratch(scratch)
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


def _child(fd: int, fn: Callable[..., Any], args: tuple, what: str, scratch: str, writable: tuple[str, ...]) -> None:
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        close_inherited({fd})
        stdout_to_stderr()
        _box.enter(scratch, writable)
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
    """Wait for ``pid`` (SIGKILL once ``grace`` seconds pass), end its process group (whatever
    it left running), reap it; how it ended, in words."""
    deadline = time.monotonic() + grace
    while exit_status(pid) is None and time.monotonic() < deadline:
        time.sleep(0.005)
    end_group(pid)
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:  # pragma: no cover - reaped elsewhere
        pass
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        return f"killed by signal {os.WTERMSIG(status)}"
    return f"exit code {os.WEXITSTATUS(status)}"


def exit_status(pid: int) -> int | None:
    """None while the child ``pid`` runs; once it ended, its exit code (−signal when killed),
    without reaping it: its pid and process group id stay its own until it is reaped."""
    try:
        info = os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
    except ChildProcessError:  # reaped already
        return -1
    if info is None:
        return None
    return info.si_status if info.si_code == os.CLD_EXITED else -info.si_status


def end_group(pid: int) -> None:
    """SIGKILL the process group that the unreaped child ``pid`` leads (a boxed child and all
    it started). A child reaped already is left alone: its ids may belong to another by now."""
    try:
        os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT | os.WSTOPPED)
        if os.getpgid(pid) == pid:
            os.killpg(pid, signal.SIGKILL)
    except (ChildProcessError, ProcessLookupError, PermissionError):
        pass


def make_scratch() -> str:
    """A fresh directory a boxed child may write (its TMPDIR); removed after it is reaped."""
    import tempfile

    return tempfile.mkdtemp(prefix="clearance-box-")


def remove_scratch(path: str) -> None:
    import shutil

    shutil.rmtree(path, ignore_errors=True)


_ISOLATION: _box.Isolation | None = None


def box_isolation() -> _box.Isolation:
    """The box this system gives user code, as a child entering it finds it (probed once a process)."""
    global _ISOLATION
    if _ISOLATION is None:
        found = run_in_child(_entered_box, what="a child to enter the box", timeout=30.0)
        _ISOLATION = _box.Isolation.from_json(found)
    return _ISOLATION


def _entered_box() -> dict[str, object]:
    here = _box.entered()
    return here.to_json() if here is not None else {}
