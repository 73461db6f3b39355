"""User code runs only in worker processes (DESIGN, Trust).

A ``module:callable`` controller, an SB3 zip loaded with ``--trust-model-code`` or an ONNX
model executes code the gate cannot vouch for: at import, at load, at every ``act``. The
deciding process never does either. It *probes* the controller in a forked child, which
loads it, reports its identity (name, SHA-256, observation and action sizes) or its load
error through a pipe, and exits; the campaign then carries a :class:`ControllerRef` (the
specification only), and every worker runs the controller in a controller process of its
own (``rollout/controller_process.py``), never in the worker that simulates and judges. Whatever the code does (print,
``sys.exit(0)``, ``os._exit(0)``, a signal, a hang), it does it in a child: the parent sees
a dead or silent worker, never a forged verdict.

Children also write nothing on the gate's stdout: file descriptor 1 is pointed at stderr
before any user code runs, so ``--json`` stays one parseable object.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import sys
from dataclasses import dataclass
from typing import Any

from clearance.errors import ClearanceError, ControllerLoadError, RuntimeFailure, expected

#: Seconds a probe may take to import and load a controller (a torch import is ~2 s here).
PROBE_TIMEOUT = 120.0


#: Seconds one batched call of a controller in its process may take before it is killed.
CALL_TIMEOUT = 60.0
#: Bytes of address space a controller process may add to what it inherits.
MEMORY_LIMIT = 4 << 30


@dataclass(frozen=True)
class ControllerRef:
    """A controller named by its source (``--controller``), loaded where it runs: in a
    controller process of each worker (``rollout/controller_process.py``), with its limits."""

    source: str
    trust_model_code: bool = False
    vecnormalize: str | None = None
    call_timeout: float = CALL_TIMEOUT
    memory_limit: int = MEMORY_LIMIT


def die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (a killed campaign leaves no orphans)."""
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, 9)  # PR_SET_PDEATHSIG, SIGKILL
    except (OSError, AttributeError):  # not Linux: workers also check getppid
        pass


def stdout_to_stderr() -> None:
    """Point this process's stdout (the descriptor and ``sys.stdout``) at stderr."""
    sys.stdout.flush()
    os.dup2(2, 1)
    sys.stdout = sys.stderr


def limit_threads() -> None:
    """One BLAS/torch thread per worker: workers are the parallelism; nested pools fight."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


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


#: The most a child's JSON answer may hold (a larger one is a protocol violation).
MAX_ANSWER = 1 << 16


def _probe_main(spec: str, domain: Any, trust: bool, vecnormalize: str | None, conn: Any) -> None:
    def answer(*fields: Any) -> None:
        conn.send_bytes(json.dumps(fields).encode())

    close_inherited({conn.fileno()})
    stdout_to_stderr()
    limit_threads()
    try:
        from clearance.policies.loader import load_controller_here

        loaded = load_controller_here(spec, domain, trust_model_code=trust, vecnormalize=vecnormalize)
        c = loaded.controller
        answer("ok", loaded.name, loaded.sha256, loaded.kind, getattr(c, "observation_dim", None),
               getattr(c, "action_dim", None), dict(loaded.options))
    except ClearanceError as exc:
        answer("error", type(exc).__name__, str(exc))
    except BaseException as exc:  # noqa: BLE001 - anything user code raises, SystemExit included
        answer("error", "ControllerLoadError",
               expected(f"a controller that loads ({spec})", f"{exc.__class__.__name__}: {exc}"[:300]))
    finally:
        os._exit(0)


def read_answer(conn: Any, what: str) -> list[Any]:
    """A child's answer: JSON (never unpickled: the child ran user code), at most MAX_ANSWER bytes."""
    try:
        answer = json.loads(conn.recv_bytes(MAX_ANSWER))
    except (OSError, ValueError, RecursionError):
        answer = None
    if not isinstance(answer, list) or not answer or answer[0] not in ("ok", "error"):
        raise RuntimeFailure(expected(f"{what} to answer in the probe protocol", "a malformed answer"))
    return answer


def probe(spec: str, domain: Any, trust_model_code: bool, vecnormalize: str | None = None
          ) -> tuple[str, str, str, int | None, int | None, dict[str, str]]:
    """Load ``spec`` in a forked child; return (name, sha256, kind, observation_dim, action_dim, options)."""
    ctx = mp.get_context("fork")
    parent_end, child_end = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_probe_main, args=(spec, domain, trust_model_code, vecnormalize, child_end), daemon=True)
    proc.start()
    child_end.close()
    try:
        if not parent_end.poll(PROBE_TIMEOUT):
            raise RuntimeFailure(expected(f"the controller {spec} to load within {PROBE_TIMEOUT:.0f} s", "no answer"))
        try:
            message = read_answer(parent_end, f"the controller {spec}")
        except RuntimeFailure:
            proc.join(5)
            if proc.exitcode is None or proc.exitcode == 0:
                raise
            raise ControllerLoadError(expected(f"a controller that loads ({spec})",
                                               f"the loading process ended with exit code {proc.exitcode} "
                                               "before it answered")) from None
    finally:
        parent_end.close()
        proc.join(2)
        if proc.is_alive():
            proc.kill()
            proc.join(2)
    if message[0] == "error":
        import clearance.errors as errors

        cls = getattr(errors, str(message[1]), ControllerLoadError)
        if not (isinstance(cls, type) and issubclass(cls, ClearanceError)):
            cls = ControllerLoadError
        raise cls(str(message[2])[:2000])
    try:
        _, name, sha, kind, obs_dim, act_dim, options = message
        if not all(isinstance(v, str) for v in (name, sha, kind)) or not isinstance(options, dict):
            raise ValueError
    except ValueError:
        raise RuntimeFailure(expected(f"the controller {spec} to answer in the probe protocol", "a malformed answer")) from None
    return name, sha, kind, obs_dim, act_dim, {str(k): str(v) for k, v in options.items()}
