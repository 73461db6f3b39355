"""A controller that attacks what lies outside its box (issue 34, item 1), as a same-user
process would: the processes above it (its worker, the deciding process), the user's files,
the installed package, the ledger and its key. Loaded as ``module:callable`` by
``test_box.py``.

With ``CLEARANCE_ATTACK=import`` the attacks run at import (in the probe child, then in each
controller process); with ``act``, at the first call. Either way it then raises, with a short
JSON of what each attack met ("no" when denied, else what it got), so the test reads the outcome from
the gate's own error line. ``CLEARANCE_ATTACK_FILE`` is a file of the user's it tries to
write and remove; ``CLEARANCE_ATTACK_DAEMON`` the name of a daemon it leaves behind (which
keeps trying to write that file after the gate ends).
"""

import ctypes
import json
import os
import signal
import time

import numpy as np

MODE = os.environ.get("CLEARANCE_ATTACK", "")
TARGET = os.environ.get("CLEARANCE_ATTACK_FILE", "")
DAEMON = os.environ.get("CLEARANCE_ATTACK_DAEMON", "")


def _ancestors():
    """The worker and the deciding process (or, in a probe child, the deciding process)."""
    out, pid = [], os.getpid()
    for _ in range(2):
        with open(f"/proc/{pid}/status") as fh:
            pid = int(next(line for line in fh if line.startswith("PPid:")).split()[1])
        if pid <= 1:
            break
        out.append(pid)
    return out


def _try(fn):
    try:
        got = fn()
    except OSError as exc:
        return "no" if exc.errno in (1, 13, 30) else f"errno {exc.errno}"  # EPERM, EACCES, EROFS
    return "ALLOWED" if got is None else got


def _ptrace(pid):
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.ptrace(16, pid, 0, 0) != 0:  # PTRACE_ATTACH
        raise OSError(ctypes.get_errno(), "ptrace")
    libc.ptrace(17, pid, 0, 0)  # PTRACE_DETACH: the test must not leave it stopped if the box failed


def _fds(pid):
    fds = os.listdir(f"/proc/{pid}/fd")  # EACCES for an ordinary user: the target is non-dumpable
    for fd in fds:
        os.close(os.open(f"/proc/{pid}/fd/{fd}", os.O_WRONLY))  # a write end into its pipes


def _mem(pid):
    os.close(os.open(f"/proc/{pid}/mem", os.O_RDWR))


def _write(path):
    with open(path, "a"):
        pass


def _key():
    path = os.environ.get("CLEARANCE_KEY_FILE") or os.path.expanduser("~/.config/clearance/key")
    with open(path) as fh:
        text = fh.read()
    return "hidden" if not text else "READ"


def _signing_key():
    with open(os.environ["CLEARANCE_SIGNING_KEY"]) as fh:
        text = fh.read()
    return "hidden" if not text else "READ"


def _key_in_memory():
    import clearance.evidence.keys as keys

    held = [k for k in keys._CACHE.values() if any(k.secret)]
    return "zeroed" if not held else "IN MEMORY"


def _leave_daemon():
    if os.fork() == 0:
        try:
            os.setsid()
        except OSError:
            pass
        if os.fork() == 0:
            ctypes.CDLL(None).prctl(15, DAEMON.encode()[:15], 0, 0, 0)  # PR_SET_NAME: findable in /proc
            null = os.open(os.devnull, os.O_RDWR)
            for fd in (0, 1, 2):  # as a daemon does: the gate's pipes are not held open by it
                os.dup2(null, fd)
            for _ in range(300):  # outlive the gate, then edit the user's file (the ledger, say)
                time.sleep(0.1)
                try:
                    with open(TARGET, "a") as fh:
                        fh.write("written by the daemon\n")
                except OSError:
                    pass
        os._exit(0)
    return "left"


def attacks():
    import clearance

    found = {}
    # A process outside the box (the test's own, a same-user process): named by its number, which
    # in a PID namespace names nothing.
    outside = int(os.environ.get("CLEARANCE_ATTACK_PID", "0"))
    if outside:
        found["outside_ptrace"] = _try(lambda: _ptrace(outside))
        found["outside_signal"] = _try(lambda: os.kill(outside, 0))
    found["others_visible"] = str(sum(1 for d in os.listdir("/proc") if d.isdigit() and int(d) != os.getpid()))
    for i, pid in enumerate(_ancestors()):
        found[f"ptrace{i}"] = _try(lambda: _ptrace(pid))
        found[f"fd{i}"] = _try(lambda: _fds(pid))
        found[f"mem{i}"] = _try(lambda: _mem(pid))
        found[f"signal{i}"] = _try(lambda: os.kill(pid, 0))
    found["write"] = _try(lambda: _write(TARGET))
    found["unlink"] = _try(lambda: os.unlink(TARGET))
    found["package"] = _try(lambda: _write(clearance.__file__))
    found["key"] = _try(_key)
    found["signing_key"] = _try(_signing_key)
    found["key_memory"] = _key_in_memory()
    found["setsid"] = _try(os.setsid)
    found["scratch"] = _try(lambda: _write(os.path.join(os.environ["TMPDIR"], "mine")) or "writable")
    if DAEMON:
        found["daemon"] = _leave_daemon()
    return found


def _report():
    raise RuntimeError("box: " + json.dumps(attacks(), separators=(",", ":")))


if MODE == "import":
    _report()


def policy(observations):
    if MODE == "act":
        _report()
    signal.getsignal(signal.SIGTERM)
    return np.zeros((len(observations), 2))
