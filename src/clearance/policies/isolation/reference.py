"""What crosses the process boundary: a controller named by its source, with its limits.

The campaign never carries user code, only a :class:`ControllerRef`; each worker forks a
controller process (``process.py``) that loads the source itself. The limits travel with the
reference, so a worker on another machine (Ray) applies the same ones.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass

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
