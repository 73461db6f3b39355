"""The controller process: user code maps observations to actions and reaches nothing else.

A ``module:callable`` controller, an SB3 zip unpickled with ``--trust-model-code`` or an
ONNX session runs code the gate cannot vouch for. In the worker, that code could replace
``SafetySpec.evaluate``, patch the simulator or write forged results into the queue to the
deciding process. So the worker forks a *controller process* for it (DESIGN, Processes):

- before any user code runs, the child closes every inherited file descriptor but its own
  pipe (the worker's result queue, the deciding process's pipes), points stdout at stderr,
  and takes resource limits: ``memory_limit`` bytes of address space beyond what the fork
  inherited (a model that allocates 8 GiB gets a MemoryError, recorded as the controller's
  error) and, per call, ``call_timeout`` seconds of wall clock (a model that loops forever
  is killed; its rollouts end with end reason ``error``);
- observations and actions cross in two shared-memory buffers (one batch each, allocated
  before the fork), and a call is one short message each way: the exchange costs tens of
  microseconds a step for the whole batch, not a copy per environment;
- the worker trusts nothing it reads back: replies are JSON (never unpickled), at most
  64 KiB, the actions are copied out of the buffer and checked (shape fixed by the buffer,
  finite) by the worker itself;
- the child draws from each rollout's own ``controller_rng``, which the worker hands it (not
  yet drawn from) when a rollout starts in a slot, so a stochastic controller's draws are
  bitwise those it would make in the worker.

The worker (and this process, where it forks one) is made non-dumpable first, so the child
cannot ptrace it or write its memory through ``/proc``, and the child enters the box
(``_box.py``) before it loads the controller: its own process group (ended with it), no
write outside its scratch directory (the ledger, the package, the home are out of reach where
Landlock is enabled), the ledger key hidden and zeroed, no ptrace, no signal out of the box.
"""

from __future__ import annotations

import json
import mmap
import os
import pickle
import select
import signal
import socket
import struct
import time
from typing import Any

import numpy as np

from clearance import _box
from clearance._child import close_inherited, harden, make_scratch, reap, remove_scratch, stdout_to_stderr
from clearance.errors import ClearanceError, RuntimeFailure, expected
from clearance.policies.base import is_stateful
from clearance.policies.isolation.calls import call_batch, describe_exception
from clearance.policies.isolation.reference import PROBE_TIMEOUT, ControllerRef, limit_threads

#: A reply larger than this is a protocol violation (failure messages are ≤ 500 characters a row).
_MAX_REPLY = 1 << 16


class _Channel:
    """One end of the socket pair between a worker and its controller process: messages framed
    by a 4-byte length, read and written with plain system calls (a round trip is ~3 of them
    a side: this is the per-step cost of running a controller in its own process)."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.fd = sock.fileno()
        self._poll = select.poll()
        self._poll.register(self.fd, select.POLLIN)

    def send(self, data: bytes) -> None:
        view = memoryview(struct.pack("<I", len(data)) + data)
        while view:
            view = view[os.write(self.fd, view):]

    def recv(self, timeout: float | None = None, limit: int = 1 << 31) -> bytes:
        """The next message. TimeoutError when ``timeout`` seconds pass first, EOFError when the
        other end closed, OSError for a message longer than ``limit`` bytes."""
        deadline = None if timeout is None else time.monotonic() + timeout
        (size,) = struct.unpack("<I", self._read(4, deadline))
        if size > limit:
            raise OSError(f"a message of {size} bytes")
        return self._read(size, deadline) if size else b""

    def _read(self, n: int, deadline: float | None) -> bytes:
        out = b""
        while len(out) < n:
            if deadline is not None and not self._poll.poll(max(0.0, deadline - time.monotonic()) * 1000):
                raise TimeoutError
            chunk = os.read(self.fd, n - len(out))
            if not chunk:
                raise EOFError
            out += chunk
        return out

    def close(self) -> None:
        self.sock.close()


class ControllerProcess:
    """The worker's handle on one controller process (forked on first use, again after a fault)."""

    def __init__(self, ref: ControllerRef, domain: Any, batch_size: int) -> None:
        self.ref, self.domain = ref, domain
        self.obs_dim, self.act_dim = int(domain.observation_dim), int(domain.action_dim)
        self.batch_size = batch_size
        self._obs_map = mmap.mmap(-1, max(1, batch_size * self.obs_dim * 4))
        self._act_map = mmap.mmap(-1, max(1, batch_size * self.act_dim * 8))
        self.obs = np.frombuffer(self._obs_map, np.float32, batch_size * self.obs_dim).reshape(batch_size, self.obs_dim)
        self.actions = np.frombuffer(self._act_map, np.float64, batch_size * self.act_dim).reshape(batch_size, self.act_dim)
        self.pid: int | None = None
        self.conn: _Channel | None = None
        self.scratch: str | None = None

    # -- the worker's side -------------------------------------------------------------
    def begin(self, slot: int, controller_rng: np.random.Generator) -> str | None:
        """A rollout starts in ``slot``, its controller drawing from ``controller_rng`` (the
        rollout's stream of the seed tree); its error message when the controller's reset fails."""
        reply = self._call(b"b" + pickle.dumps((slot, controller_rng)))
        if isinstance(reply, str):
            return reply
        error = reply.get("error")
        return None if error is None else "controller reset raised " + str(error)[:500]

    def act(self, obs: np.ndarray, slots: list[int]) -> tuple[np.ndarray, dict[int, str]]:
        """Actions for the rows of ``obs`` (row j runs in ``slots[j]``) and the rows that failed."""
        n = len(obs)
        self.obs[:n] = obs
        reply = self._call(b"a" + np.asarray(slots, dtype=np.int32).tobytes())
        if isinstance(reply, str):
            return np.zeros((n, self.act_dim)), dict.fromkeys(range(n), reply)
        actions = np.array(self.actions[:n])  # a copy: the child may write the buffer at any time
        failures: dict[int, str] = {}
        for key, message in reply.items():
            if not (isinstance(key, str) and key.isdigit() and int(key) < n):
                return np.zeros((n, self.act_dim)), dict.fromkeys(range(n), self._violation("a reply row out of range"))
            failures[int(key)] = str(message)[:500]
        for j in np.flatnonzero(~np.isfinite(actions).all(axis=1)):
            failures.setdefault(int(j), f"controller returned a non-finite action {actions[j].tolist()}")
        return actions, failures

    def close(self) -> None:
        self._kill()

    # -- plumbing ----------------------------------------------------------------------
    def _start(self) -> None:
        harden()
        self.scratch = make_scratch()
        ours, theirs = socket.socketpair()
        pid = os.fork()
        if pid == 0:  # the child: never returns
            ours.close()
            _child_main(_Channel(theirs), self)
        theirs.close()
        self.pid, self.conn = pid, _Channel(ours)
        reply = self._read(PROBE_TIMEOUT)
        if not isinstance(reply, dict) or reply.get("ready") is not True:
            self._kill()
            why = reply if isinstance(reply, str) else str(reply.get("error"))[:300]
            raise RuntimeFailure(expected(f"the controller {self.ref.source} to load in its process", why))

    def _call(self, message: bytes) -> dict[str, Any] | str:
        """Send ``message``; the JSON reply, or (a fault, the process killed) the message for the rows."""
        if self.conn is None:
            self._start()
        try:
            self.conn.send(message)  # type: ignore[union-attr]  # _start connects or raises
        except OSError:
            return self._ended()
        return self._read(self.ref.call_timeout)

    def _read(self, timeout: float) -> dict[str, Any] | str:
        try:
            data = self.conn.recv(timeout, _MAX_REPLY)  # type: ignore[union-attr]
        except TimeoutError:
            self._kill()
            return f"controller did not answer within {timeout:g} s (its process was killed)"
        except (EOFError, OSError):
            return self._ended()
        if not data:
            return {}
        try:
            reply = json.loads(data)
        except (ValueError, RecursionError):
            return self._violation("a reply that is not JSON")
        return reply if isinstance(reply, dict) else self._violation("a reply that is not an object")

    def _violation(self, what: str) -> str:
        self._kill()
        return f"controller process broke the protocol ({what}; its process was killed)"

    def _ended(self) -> str:
        status = self._kill()
        return f"controller process ended ({status})"

    def _kill(self) -> str:
        """End the child (if any) and reap it; how it ended, in words."""
        pid, self.pid = self.pid, None
        if self.conn is not None:
            self.conn.close()
            self.conn = None
        status = "not running" if pid is None else reap(pid, grace=0.5)
        if self.scratch is not None:
            remove_scratch(self.scratch)
            self.scratch = None
        return status


# -- the child's side ------------------------------------------------------------------
def _limit_memory(extra: int) -> None:
    import resource

    try:
        with open("/proc/self/status") as fh:
            size = next(int(line.split()[1]) * 1024 for line in fh if line.startswith("VmSize:"))
    except (OSError, StopIteration, ValueError):
        return
    # Never above a limit the user already set (``ulimit -v``): an ordinary user cannot raise it.
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = size + extra if hard == resource.RLIM_INFINITY else min(size + extra, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


def _child_main(conn: _Channel, handle: ControllerProcess) -> None:
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        close_inherited({conn.fd})
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        os.close(devnull)
        stdout_to_stderr()
        _box.enter(handle.scratch)
        limit_threads()
        if handle.ref.memory_limit:
            _limit_memory(handle.ref.memory_limit)
        _serve(conn, handle)
    except BaseException:  # noqa: BLE001 - user code may raise SystemExit; the worker sees EOF
        code = 1
    os._exit(code)


def _serve(conn: _Channel, handle: ControllerProcess) -> None:
    from clearance.policies.loader import load_controller_here

    ref = handle.ref
    try:
        controller: Any = load_controller_here(ref.source, handle.domain, trust_model_code=ref.trust_model_code,
                                               vecnormalize=ref.vecnormalize).controller
    except BaseException as exc:  # noqa: BLE001
        why = str(exc) if isinstance(exc, ClearanceError) else describe_exception(exc)
        conn.send(json.dumps({"error": why[:500]}).encode())
        return
    conn.send(b'{"ready": true}')
    stateful = is_stateful(controller)
    rngs: dict[int, np.random.Generator] = {}
    while True:
        try:
            message = conn.recv()
        except EOFError:
            return
        if message[:1] == b"b":  # a rollout begins in a slot: its controller stream, a reset
            slot, rngs[slot] = pickle.loads(message[1:])  # from the worker, which forked us: trusted
            error = None
            if stateful:
                try:
                    controller.reset([slot])
                except Exception as exc:
                    error = describe_exception(exc)
            conn.send(b"" if error is None else json.dumps({"error": error}).encode())
            continue
        slots = np.frombuffer(message, dtype=np.int32, offset=1).tolist()
        n = len(slots)
        obs = np.array(handle.obs[:n])
        actions, failures = call_batch(controller, obs, [rngs[s] for s in slots], handle.act_dim,
                                       slots if stateful else None)
        handle.actions[:n] = actions
        conn.send(json.dumps({str(j): m for j, m in failures.items()}).encode() if failures else b"")
