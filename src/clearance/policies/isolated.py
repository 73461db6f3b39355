"""User code runs only in a controller process beside each worker (DESIGN, Processes and Trust).

A ``module:callable`` controller, an SB3 zip loaded with ``--trust-model-code`` or an ONNX
model executes code the gate cannot vouch for: at import, at load, at every ``act``. The
deciding process never does either. It *probes* the controller in a forked child, which
loads it, reports its identity (name, SHA-256, observation and action sizes) or its load
error through a pipe, and exits; the campaign then carries a :class:`ControllerRef` (the
specification only), and every worker runs the controller in a controller process of its
own (``rollout/controller_process.py``), never in the worker that simulates and judges.
Whatever the code does (print, ``sys.exit(0)``, ``os._exit(0)``, a signal, a hang), it does
it in a child: the parent sees a dead or silent child, never a forged verdict.

Children also write nothing on the gate's stdout: file descriptor 1 is pointed at stderr
before any user code runs, so ``--json`` stays one parseable object.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from clearance._child import run_in_child
from clearance.errors import ControllerLoadError, RuntimeFailure, expected
from clearance.policies.base import CONTROLLER_KINDS, ControllerKind, LoadedController, declared_space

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


@dataclass(frozen=True)
class ProbeAnswer:
    """What a probed controller told about itself: its identity (name, SHA-256, kind, how it was
    loaded), sizes and declared action space, and — a built-in only — the digests it was
    recorded under before built-ins declared their identities."""

    name: str
    sha256: str
    kind: ControllerKind
    observation_dim: int | None
    action_dim: int | None
    options: dict[str, str]
    space: dict[str, Any] | None
    recorded_as: tuple[str, ...] = ()


def _load_for_probe(load: Callable[..., LoadedController], source: str, domain: Any, trust: bool,
                    vecnormalize: str | None) -> list[Any]:
    limit_threads()

    # The parent checks the answer against the domain (check_fits): a controller that declares
    # discrete actions is answered, so the parent can choose the domain's discrete twin.
    loaded = load(source, domain, trust_model_code=trust, vecnormalize=vecnormalize, check=False)
    c = loaded.controller
    return [loaded.name, loaded.sha256, loaded.kind, getattr(c, "observation_dim", None),
            getattr(c, "action_dim", None), dict(loaded.options), declared_space(c), list(loaded.recorded_as)]


def probe(load: Callable[..., LoadedController], source: str, domain: Any, trust_model_code: bool,
          vecnormalize: str | None = None) -> ProbeAnswer:
    """Load ``source`` with ``load`` (``loader.load_controller_here``, handed in: the loader calls the
    probe, and the probe does not import the loader) in a forked child; return what it answered,
    checked for shape."""
    answer = run_in_child(_load_for_probe, load, source, domain, trust_model_code, vecnormalize,
                          what=f"a controller that loads ({source})", timeout=PROBE_TIMEOUT,
                          error_class=ControllerLoadError)
    try:
        name, sha, kind, obs_dim, act_dim, options, space, recorded = answer
        if not all(isinstance(v, str) for v in (name, sha, kind)) or kind not in CONTROLLER_KINDS or not isinstance(
                options, dict) or not (space is None or isinstance(space, dict)) or not all(
                isinstance(d, str) for d in recorded):
            raise ValueError
    except (TypeError, ValueError):
        raise RuntimeFailure(expected(f"the controller {source} to answer in the probe protocol", "a malformed answer")) from None
    # Only a built-in was recorded under another digest (code the user runs has one identity).
    return ProbeAnswer(name, sha, kind, obs_dim, act_dim, {str(k): str(v) for k, v in options.items()}, space,
                       tuple(recorded) if kind == "builtin" else ())
