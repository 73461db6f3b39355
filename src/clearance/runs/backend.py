"""Where rollouts run: local worker processes (the default), Ray, or a backend object.

One constructor for the CLI (``--backend``/``--address``) and the API (``backend=``): a Ray
cluster that cannot be reached, or a missing ``ray`` extra, is refused before any work.
"""

from __future__ import annotations

from typing import Any

from clearance.errors import InvalidInputError, expected
from clearance.rollout.backend import Backend


def make_backend(backend: Any, workers: int | None, stall_timeout: float | None, address: str | None = None) -> Any:
    """None for local worker processes, a preflighted ``RayBackend`` for ``"ray"``, or ``backend`` itself."""
    if address is not None and backend != "ray":
        raise InvalidInputError(expected("--address only with --backend ray", address))
    if backend in (None, "local"):
        return None
    if backend == "ray":
        from clearance.rollout.ray_backend import RayBackend, import_ray

        if address is not None and not address.strip():
            raise InvalidInputError(expected("a Ray address (local, auto or HOST:PORT)", address))
        import_ray()  # a clear error before any work when the extra is missing
        ray = RayBackend(address=address, num_cpus=workers, stall_timeout=stall_timeout or 600.0)
        ray.preflight()  # an unreachable or missing cluster is refused before any work
        return ray
    if isinstance(backend, Backend):
        return backend
    raise InvalidInputError(expected("backend 'local', 'ray' or an object with run(task, indices, should_stop)",
                                     repr(backend)[:60]))
