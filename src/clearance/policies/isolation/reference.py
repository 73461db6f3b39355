"""What crosses the process boundary: a controller named by its source, with its limits.

The campaign never carries user code, only a :class:`ControllerRef`; each worker forks a
controller process (``process.py``) that loads the source itself. The limits travel with the
reference, so a worker on another machine (Ray) applies the same ones.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from typing import Any

#: Seconds a probe (or a controller process) may take to import and load a controller (a torch
#: import is ~2 s here).
PROBE_TIMEOUT = 120.0
#: Seconds one batched call of a controller in its process may take before it is killed.
CALL_TIMEOUT = 60.0
#: Bytes of address space a controller process may add to what it inherits.
MEMORY_LIMIT = 4 << 30


@dataclass(frozen=True)
class ControllerRef:
    """A controller named by its source (``--controller``), loaded where it runs: in a
    controller process of each worker (``process.py``), with its limits."""

    source: str
    trust_model_code: bool = False
    vecnormalize: str | None = None
    call_timeout: float = CALL_TIMEOUT
    memory_limit: int = MEMORY_LIMIT


def thread_pools() -> Any:
    """This process's BLAS/OpenMP thread pools (threadpoolctl's scan of the loaded libraries).

    A process about to fork rollout workers scans here (~1 ms) and hands the result to each: a
    forked worker holds the same libraries, and the worker that scanned for itself imported
    threadpoolctl and scanned at every block of every campaign (``bench/worker_start.py``)."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        return None
    return ThreadpoolController()


def limit_threads(pools: Any = None) -> None:
    """One BLAS/torch thread per worker: workers are the parallelism; nested pools fight.
    ``pools``: the scan its parent made just before forking it (``thread_pools``), else scanned here."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    pools = pools if pools is not None else thread_pools()
    if pools is not None:
        pools.limit(limits=1)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)
