"""The local backend: worker processes that each run whole rollouts on their own batch.

Indices are cut into small chunks, queued in index order; each worker pulls a chunk
whenever a slot of its batch is free, so both cores stay busy and results arrive
roughly in index order (the caller re-orders them exactly). Workers are started with
``fork`` (cheap: nothing to import or unpickle), never ``spawn``. When the caller says
stop (the rule decided), workers finish the step they are in and exit; rollouts already
finished are still delivered.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from clearance.errors import RuntimeFailure
from clearance.evidence.records import RolloutResult
from clearance.rollout.engine import RolloutTask, simulate

_DONE = "done"
_RESULT = "result"
_FAILED = "failed"


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def _chunks(indices: Sequence[int], size: int) -> list[list[int]]:
    return [list(indices[i:i + size]) for i in range(0, len(indices), size)]


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this worker when its parent dies (a killed campaign leaves no orphans)."""
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the getppid check below still ends the worker
        pass


def _worker_main(worker_id: int, task: RolloutTask, tasks: Any, results: Any, stop: Any, parent: int) -> None:
    _die_with_parent()
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(0)
    pending: list[int] = []

    def stopped() -> bool:
        return stop.is_set() or os.getppid() != parent

    def feed() -> Iterator[int]:
        # A lazy index stream: pull the next chunk only when a slot needs an index.
        while not stopped():
            if pending:
                yield pending.pop(0)
                continue
            try:
                chunk = tasks.get(timeout=0.05)
            except queue_mod.Empty:
                continue
            if chunk is None:
                return
            pending.extend(chunk)

    try:
        for result in simulate(task, feed(), stopped):
            results.put((_RESULT, worker_id, result))
        results.put((_DONE, worker_id, None))
    except BaseException as exc:  # report, then die: the parent decides what to do
        results.put((_FAILED, worker_id, f"{exc.__class__.__name__}: {exc}"))


class LocalBackend:
    """Run rollouts on ``workers`` local processes (or in this process when workers = 1)."""

    name = "local"

    def __init__(self, workers: int | None = None, chunk_size: int = 4, stall_timeout: float = 600.0) -> None:
        self.workers = workers or default_workers()
        self.chunk_size = chunk_size
        #: No rollout finishing for this long means a worker is stuck (a hung controller or
        #: environment): the campaign stops with exit 4 instead of hanging a deployment gate.
        self.stall_timeout = stall_timeout

    def run(self, task: RolloutTask, indices: Sequence[int], should_stop: Callable[[], bool]
            ) -> Iterator[RolloutResult]:
        """Yield results as they finish (any order). Stops early once ``should_stop()``."""
        if not indices:
            return
        if self.workers == 1:
            yield from self._run_inline(task, indices, should_stop)
            return
        yield from self._run_processes(task, indices, should_stop)

    def _run_inline(self, task, indices, should_stop) -> Iterator[RolloutResult]:
        yield from simulate(task, list(indices), should_stop)

    def _run_processes(self, task, indices, should_stop) -> Iterator[RolloutResult]:
        ctx = mp.get_context("fork")
        tasks, results, stop = ctx.Queue(), ctx.Queue(), ctx.Event()
        for chunk in _chunks(indices, self.chunk_size):
            tasks.put(chunk)
        # A handful of rollouts does not pay for a second process (fork + imports ~0.2 s):
        # one worker per batch_size/4 rollouts, at most ``workers``.
        n = max(1, min(self.workers, len(indices) // max(1, task.batch_size // 4), len(indices)))
        for _ in range(n):
            tasks.put(None)
        procs = [ctx.Process(target=_worker_main, args=(w, task, tasks, results, stop, os.getpid()), daemon=True)
                 for w in range(n)]
        for p in procs:
            p.start()
        running = set(range(n))
        failure: str | None = None
        last_message = time.monotonic()
        try:
            while running:
                if should_stop() and not stop.is_set():
                    stop.set()
                try:
                    kind, wid, payload = results.get(timeout=0.2)
                except queue_mod.Empty:
                    for w in list(running):
                        if not procs[w].is_alive():
                            # Give its last messages a moment to arrive before calling it dead.
                            time.sleep(0.1)
                            if results.empty():
                                running.discard(w)
                                failure = failure or f"worker {w} died (exit code {procs[w].exitcode})"
                    silent = time.monotonic() - last_message
                    if silent > self.stall_timeout:
                        failure = failure or (f"no rollout finished for {silent:.0f} s (a worker is stuck: a hung "
                                              "controller or environment?)")
                        break  # the workers are terminated below
                    if stop.is_set() and silent > 10.0:
                        break  # told to stop and still busy: a stuck worker will not answer
                    if failure and not stop.is_set():
                        stop.set()
                    continue
                last_message = time.monotonic()
                if kind == _RESULT:
                    yield payload
                elif kind == _DONE:
                    running.discard(wid)
                else:
                    running.discard(wid)
                    failure = failure or f"worker {wid} failed: {payload}"
                if failure and not stop.is_set():
                    stop.set()
        finally:
            stop.set()
            for p in procs:
                p.join(timeout=5)
                if p.is_alive():
                    p.terminate()
                    p.join(timeout=5)
            tasks.cancel_join_thread()
            results.cancel_join_thread()
        if failure:
            raise RuntimeFailure(f"expected the rollout workers to finish, got {failure}; "
                                 "finished rollouts are in the ledger, continue with --resume")
