"""The process boundary: user code runs only in children, and the gate reads back only data.

A ``module:callable`` controller, an SB3 zip loaded with ``--trust-model-code`` or an ONNX
model executes code the gate cannot vouch for: at import, at load, at every ``act``. The
deciding process never does either (ARCHITECTURE.md, Processes and Trust):

- ``reference.py`` — what a campaign carries instead of the code: a :class:`ControllerRef`
  (the source and its limits);
- ``probe.py`` — the one load in a forked child per command, answered as a frozen
  :class:`ProbeAnswer` (identity, sizes, declared action space) or a load error;
- ``process.py`` — the controller process beside each worker (:class:`ControllerProcess`):
  observations in and actions out through shared memory, replies JSON, limits on memory and
  time, the box entered before the controller loads;
- ``calls.py`` — the one rule for a batched call and its faults, applied alike in a worker
  (our own controllers) and in a controller process (user code).

Whatever the code does (print, ``sys.exit(0)``, ``os._exit(0)``, a signal, a hang), it does it
in a child: the parent sees a dead or silent child, never a forged verdict. Children write
nothing on the gate's stdout: descriptor 1 points at stderr before any user code runs.
"""

# ``probe`` (the function) is imported from ``isolation.probe``: re-exported here it would hide
# the module of the same name.
from clearance.policies.isolation.probe import ProbeAnswer
from clearance.policies.isolation.reference import (
    CALL_TIMEOUT,
    MEMORY_LIMIT,
    PROBE_TIMEOUT,
    ControllerRef,
    limit_threads,
    thread_pools,
)

__all__ = ["CALL_TIMEOUT", "MEMORY_LIMIT", "PROBE_TIMEOUT", "ControllerRef", "ProbeAnswer", "limit_threads",
           "thread_pools"]
