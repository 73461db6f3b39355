"""User code runs only in worker processes (DESIGN, Trust).

A ``module:callable`` controller or an SB3 zip loaded with ``--trust-model-code`` executes
code the gate cannot vouch for: at import, at load, at every ``act``. The deciding process
never does either. It *probes* the controller in a forked child, which loads it, reports
its identity (name, SHA-256, observation and action sizes) or its load error through a
pipe, and exits; the campaign then carries a :class:`ControllerRef` (the specification
only), and every worker loads the controller itself. Whatever the code does (print,
``sys.exit(0)``, ``os._exit(0)``, a signal, a hang), it does it in a child: the parent sees
a dead or silent worker, never a forged verdict.

Children also write nothing on the gate's stdout: file descriptor 1 is pointed at stderr
before any user code runs, so ``--json`` stays one parseable object.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
from dataclasses import dataclass
from typing import Any

from clearance.errors import ClearanceError, ControllerLoadError, RuntimeFailure, expected

#: Seconds a probe may take to import and load a controller (a torch import is ~2 s here).
PROBE_TIMEOUT = 120.0


@dataclass(frozen=True)
class ControllerRef:
    """A controller named by its source (``--controller``), loaded where it runs (in a worker)."""

    source: str
    trust_model_code: bool = False
    vecnormalize: str | None = None


_CACHE: dict[tuple[str, bool, str | None], Any] = {}


def resolve(controller: Any, domain: Any) -> Any:
    """The controller object of ``controller`` (a ref is loaded once per process)."""
    if not isinstance(controller, ControllerRef):
        return controller
    key = (controller.source, controller.trust_model_code, controller.vecnormalize)
    if key not in _CACHE:
        from clearance.policies.loader import load_controller_here

        _CACHE[key] = load_controller_here(controller.source, domain, trust_model_code=controller.trust_model_code,
                                           vecnormalize=controller.vecnormalize)
    return _CACHE[key].controller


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


def _probe_main(spec: str, domain: Any, trust: bool, vecnormalize: str | None, conn: Any) -> None:
    stdout_to_stderr()
    limit_threads()
    try:
        from clearance.policies.loader import load_controller_here

        loaded = load_controller_here(spec, domain, trust_model_code=trust, vecnormalize=vecnormalize)
        c = loaded.controller
        conn.send(("ok", loaded.name, loaded.sha256, loaded.kind, getattr(c, "observation_dim", None),
                   getattr(c, "action_dim", None), dict(loaded.options)))
    except ClearanceError as exc:
        conn.send(("error", type(exc).__name__, str(exc)))
    except BaseException as exc:  # noqa: BLE001 - anything user code raises, SystemExit included
        conn.send(("error", "ControllerLoadError",
                   expected(f"a controller that loads ({spec})", f"{exc.__class__.__name__}: {exc}"[:300])))
    finally:
        conn.close()
        os._exit(0)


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
            message = parent_end.recv()
        except EOFError:
            proc.join(5)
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

        cls = getattr(errors, message[1], ControllerLoadError)
        raise cls(message[2])
    _, name, sha, kind, obs_dim, act_dim, options = message
    return name, sha, kind, obs_dim, act_dim, options
