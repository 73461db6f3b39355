"""The Ray backend: chunks of rollout indices become Ray tasks.

The campaign's task (domain, controller, condition distribution, spec, master seed) goes
into the object store once; each Ray task runs one chunk of indices with the same batched
engine as a local worker and returns its results. Results are handed back as chunks
finish; the campaign re-orders them by index exactly as it does locally, so outcomes are
identical to the local backend for the same master seed. Once the rule decides, the
outstanding tasks are cancelled. A task whose worker dies is retried by Ray
(``max_retries``), so a lost worker's chunk is rerun; a cluster that goes away stops the
campaign with a resumable ledger.

User code runs on a Ray node as it does here: a user-code controller in its box beside the engine
(``policies/isolation/``), and a plug-in domain's code — which runs in the engine itself — not in
Ray's worker but in a boxed child of it (``LocalBackend`` with one worker: its results cross back
as validated JSON, never as a pickle). So the Ray worker runs only clearance's and Ray's code, and
what it pickles back is clearance's own objects. Each chunk returns the box its node gives user
code; with ``require_isolation`` a chunk whose node boxes partially runs nothing and stops the
campaign (exit 2), as ``--require-isolation`` does locally.

Ray is an optional extra (``pip install 'clearance[ray]'``), imported only here, lazily.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from clearance._imports import optional_import
from clearance.errors import InvalidInputError, IsolationError, RuntimeFailure, expected
from clearance.evidence.records import RolloutResult
from clearance.rollout.engine import RolloutTask, simulate


def import_ray() -> Any:
    return optional_import("ray", "--backend ray", "ray")


def cluster_file() -> Path:
    """Where ``ray start`` records the last cluster it started (``ray.init`` reads it for
    ``address=None`` and ``"auto"``): ``$RAY_TMPDIR/ray``, else ``$TMPDIR/ray``, else ``/tmp/ray``."""
    root = os.environ.get("RAY_TMPDIR") or os.environ.get("TMPDIR") or "/tmp"
    return Path(root) / "ray" / "ray_current_cluster"


def resolve_address(flag: str | None) -> tuple[str, str]:
    """Which Ray to use, and where that choice came from, without asking Ray.

    ``--address`` wins, then ``RAY_ADDRESS``; with neither, ``"local"``: a private local
    instance, never a cluster that a stale ``ray_current_cluster`` file names. ``auto``
    means the cluster in that file (refused when there is none).

    >>> resolve_address("10.0.0.5:6379")
    ('10.0.0.5:6379', '--address')
    """
    if flag:
        address, source = flag, "--address"
    elif os.environ.get("RAY_ADDRESS"):
        address, source = os.environ["RAY_ADDRESS"], "RAY_ADDRESS"
    else:
        return "local", "default"
    if address == "auto":
        path = cluster_file()
        try:
            recorded = path.read_text().strip()
        except OSError:
            recorded = ""
        if not recorded:
            raise InvalidInputError(expected(f"a running Ray cluster for {source} auto (recorded in {path})",
                                             "no cluster file"))
        return recorded, f"{source} auto, from {path}"
    return address, source


def _check_reachable(address: str, source: str, timeout: float = 3.0) -> None:
    """Refuse an unreachable HOST:PORT at once (ray.init would retry for minutes)."""
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit():
        raise InvalidInputError(expected(f"local, auto or HOST:PORT as the Ray address ({source})", address))
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise InvalidInputError(expected(f"a reachable Ray cluster at {address} ({source})",
                                         f"{exc.__class__.__name__}: {exc}")) from None


def _run_chunk(task: RolloutTask, chunk: list[int], require_isolation: bool = False
               ) -> tuple[list[RolloutResult], dict[str, Any] | None]:
    """On a Ray worker: the chunk's results and the box this node gives user code (None: the
    task runs none). Nothing runs where the box is partial and ``require_isolation``."""
    from clearance._child import box_isolation
    from clearance.rollout.local import LocalBackend, runs_domain_code, runs_user_code

    if not runs_user_code(task):
        return list(simulate(task, chunk)), None
    box = box_isolation()
    record = {**box.to_json(), "node": socket.gethostname()[:100]}
    if require_isolation and not box.complete:
        return [], record
    if runs_domain_code(task):  # the domain's code in a boxed child, its results back as JSON
        return list(LocalBackend(workers=1).run(task, chunk, lambda: False)), record
    return list(simulate(task, chunk)), record


def check_node_box(record: dict[str, Any] | None) -> None:
    """Refuse (exit 2) the results of a node whose box is partial: ``--require-isolation`` on Ray."""
    from clearance._box import Isolation

    if record is None:
        return
    found = Isolation.from_json(record)
    if not found.complete:
        raise IsolationError(expected("--require-isolation: user code boxed by namespaces, Landlock and seccomp on "
                                      "every Ray node", f"node {str(record.get('node'))[:100]!r}: {found.describe()}"))


class RayBackend:
    name = "ray"

    def __init__(self, address: str | None = None, chunk_size: int = 16, max_in_flight: int | None = None,
                 num_cpus: int | None = None, max_retries: int = 3, stall_timeout: float = 600.0,
                 require_isolation: bool = False) -> None:
        self.address = address
        #: Each node's box checked as its chunks return (``campaign.settings.check_isolation`` sets it).
        self.require_isolation = require_isolation
        #: No chunk finishing for this long stops the campaign (exit 4), as on the local backend.
        self.stall_timeout = stall_timeout
        self.chunk_size = chunk_size
        self.max_in_flight = max_in_flight
        self.num_cpus = num_cpus
        self.max_retries = max_retries

    def preflight(self) -> None:
        """Resolve the address and check a join is reachable, before any work is done."""
        address, source = resolve_address(self.address)
        if address != "local":
            _check_reachable(address, source)

    def connect(self) -> Any:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no network calls home from a CI box
        os.environ.setdefault("RAY_ACCEL_ENV_VAR_OVERRIDE_ON_ZERO", "0")
        ray = import_ray()
        if ray.is_initialized():
            return ray
        address, source = resolve_address(self.address)
        kwargs: dict[str, Any] = {"ignore_reinit_error": True, "include_dashboard": False, "logging_level": "ERROR",
                                  "log_to_driver": False, "address": address}
        if address == "local":
            if self.num_cpus:
                kwargs["num_cpus"] = self.num_cpus
        else:
            _check_reachable(address, source)
        try:
            ray.init(**kwargs)
        except Exception as exc:  # Ray raises ConnectionError, RuntimeError, ValueError …
            where = "a private local Ray instance" if address == "local" else f"a reachable Ray cluster at {address}"
            raise InvalidInputError(expected(f"{where} ({source})",
                                             f"{exc.__class__.__name__}: {str(exc).splitlines()[0][:160]}")) from None
        return ray

    def run(self, task: RolloutTask, indices: Sequence[int], should_stop: Callable[[], bool]
            ) -> Iterator[RolloutResult]:
        if not indices:
            return
        ray = self.connect()
        remote = ray.remote(max_retries=self.max_retries, retry_exceptions=False)(_run_chunk)
        task_ref = ray.put(task)
        chunks = [list(indices[i:i + self.chunk_size]) for i in range(0, len(indices), self.chunk_size)]
        cpus = int(ray.cluster_resources().get("CPU", 1))
        limit = self.max_in_flight or max(2, 2 * cpus)
        pending: dict[Any, int] = {}
        next_chunk = 0
        last_result = time.monotonic()
        try:
            while next_chunk < len(chunks) or pending:
                while next_chunk < len(chunks) and len(pending) < limit and not should_stop():
                    pending[remote.remote(task_ref, chunks[next_chunk], self.require_isolation)] = next_chunk
                    next_chunk += 1
                if not pending:
                    break
                done, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
                if done:
                    last_result = time.monotonic()
                elif time.monotonic() - last_result > self.stall_timeout:
                    raise RuntimeFailure(f"expected the Ray tasks to finish, got no chunk finished for "
                                         f"{self.stall_timeout:g} s (a stuck worker?); finished rollouts are in the "
                                         "ledger, continue with --resume")
                for ref in done:
                    pending.pop(ref)
                    try:
                        results, box = ray.get(ref)
                    except Exception as exc:
                        raise RuntimeFailure(f"expected the Ray cluster to finish its tasks, got "
                                             f"{exc.__class__.__name__}: {str(exc).splitlines()[0][:160]}; finished "
                                             "rollouts are in the ledger, continue with --resume") from None
                    if self.require_isolation:
                        check_node_box(box)
                    yield from results
                if should_stop():
                    break
        finally:
            for ref in pending:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # already finished or the cluster is gone
                    pass
