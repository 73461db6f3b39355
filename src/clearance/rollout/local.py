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
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from clearance import _box
from clearance._child import (
    die_with_parent,
    end_group,
    exit_status,
    harden,
    make_scratch,
    remove_scratch,
    stdout_to_stderr,
)
from clearance._machine import default_workers
from clearance.errors import DomainError, RuntimeFailure
from clearance.evidence.records import RolloutResult
from clearance.policies.isolation import limit_threads, thread_pools
from clearance.rollout import wire
from clearance.rollout.engine import PENDING, RolloutTask, close_controller_processes, simulate

_DONE, _RESULT, _FAILED = wire.DONE, wire.RESULT, wire.FAILED


def _chunks(indices: Sequence[int], size: int) -> list[list[int]]:
    return [list(indices[i:i + size]) for i in range(0, len(indices), size)]


def _pin(worker_id: int) -> None:
    """Keep worker w (and the controller process it forks, which inherits this) on one core of
    those this process may use. A worker and its controller process take turns, never run at
    once: on one core, a call costs a context switch; across two, waking an idle core costs
    more than the call (measured: 240 µs vs 400 µs a PPO call on this machine's VM)."""
    if not hasattr(os, "sched_setaffinity"):
        return
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) > 1:
        os.sched_setaffinity(0, {cores[worker_id % len(cores)]})


def _worker_main(worker_id: int, task: RolloutTask, tasks: Any, results: Any, stop: Any, parent: int,
                 others: Sequence[Any] = (), scratch: str | None = None, pools: Any = None) -> None:
    die_with_parent()
    for conn in others:  # the other workers' pipes and the deciding process's ends: not this worker's to touch
        conn.close()
    harden()  # nothing this worker forks (a controller process) may ptrace it
    if scratch is not None:  # it runs a plug-in domain's code: in the box, as any user code
        _box.enter(scratch)
    if not _box.parent_alive(parent):  # the parent died before prctl took effect
        os._exit(0)
    _pin(worker_id)
    # The deciding process handles the signals; a worker ends when told or when its parent dies.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    stdout_to_stderr()
    limit_threads(pools)
    pending: list[int] = []

    def stopped() -> bool:
        return stop.is_set() or not _box.parent_alive(parent)


    def feed() -> Iterator[int]:
        # A lazy index stream: pull the next chunk only when a slot needs an index.
        while not stopped():
            if pending:
                yield pending.pop(0)
                continue
            try:
                chunk = tasks.get_nowait()
            except queue_mod.Empty:
                yield PENDING  # nothing released yet: this slot waits, the others step on
                continue
            if chunk is None:
                return
            pending.extend(chunk)

    def send(kind: str, payload: Any = None) -> None:
        results.send_bytes(wire.encode(kind, worker_id, payload))  # JSON bytes, never a pickle

    try:
        for result in simulate(task, feed(), stopped):
            send(_RESULT, result)
        send(_DONE)
    except DomainError as exc:  # the domain broke its protocol: bad input, said as such
        send(_FAILED, ["domain", str(exc)])
    except BaseException as exc:  # report, then die: the parent decides what to do
        send(_FAILED, f"{exc.__class__.__name__}: {exc}")
    finally:
        close_controller_processes()


#: Seconds a worker gets to exit after SIGTERM before SIGKILL.
KILL_GRACE = 2.0
#: How long stopped workers get to exit on their own (a rollout in progress ends first) — unless
#: they were all silent past the stall timeout: a stuck worker is terminated at once.
EXIT_GRACE = 5.0
#: Seconds between looks for a finished worker's exit: the first, doubling up to the last (a worker
#: told to stop exits within a few ms; a block of instant rollouts waited 10 ms for it).
EXIT_POLL = (0.0005, 0.01)


def _protocol_violation(kind: Any, wid: Any, payload: Any, workers: int, task: RolloutTask,
                        outstanding: set[int]) -> str | None:
    """A message no honest worker sends: the wrong shape, an index not asked for (or twice),
    or a seed that is not the one the campaign's seed tree gives that index."""
    if kind == "malformed":
        return f"worker {wid} broke the result protocol ({payload})"
    if kind not in (_RESULT, _DONE, _FAILED) or not isinstance(wid, int) or not 0 <= wid < workers:
        return f"a worker broke the result protocol (message {str(kind)[:40]!r})"
    if kind != _RESULT:
        return None
    if not isinstance(payload, RolloutResult) or payload.index not in outstanding:
        return f"worker {wid} sent a result that was not asked for ({type(payload).__name__})"
    if payload.seed != task.env_seed_of(payload.index):
        return f"worker {wid} sent rollout {payload.index} with a seed that is not its own"
    if task.points is not None and payload.conditions != dict(task.points[payload.index]):
        return f"worker {wid} sent rollout {payload.index} under conditions the search did not choose"
    return None


class LocalBackend:
    """Run rollouts on ``workers`` local processes (or in this process when workers = 1)."""

    name = "local"

    def __init__(self, workers: int | None = None, chunk_size: int = 4, stall_timeout: float = 600.0) -> None:
        # More processes than cores only contend (rows do not depend on the count): at most the
        # cores this process may use, and at most the work (below).
        self.workers = min(workers or default_workers(), default_workers())
        self.chunk_size = chunk_size
        #: No rollout finishing for this long means a worker is stuck (a hung controller or
        #: environment): the campaign stops with exit 4 instead of hanging a deployment gate.
        self.stall_timeout = stall_timeout

    def run(self, task: RolloutTask, indices: Sequence[int], should_stop: Callable[[], bool],
            frontier: Callable[[int], int] | None = None) -> Iterator[RolloutResult]:
        """Yield results as they finish (any order). Stops early once ``should_stop()``.

        ``frontier(workers)``, when given, is the first index not worth starting yet (the rule
        cannot stop before the rollouts below it are in): indices are handed to the workers only
        below it, so a slow environment computes about as many rollouts as the decision needs.
        Always in worker processes, one worker included: the controller's code never runs in
        the process that decides, and the stall watchdog covers every layout.
        """
        if not indices:
            return
        yield from self._run_processes(task, indices, should_stop, frontier)

    def _run_processes(self, task: RolloutTask, indices: Sequence[int], should_stop: Callable[[], bool],
                       frontier: Callable[[int], int] | None) -> Iterator[RolloutResult]:
        ctx = mp.get_context("fork")
        tasks, stop = ctx.Queue(), ctx.Event()
        # A handful of rollouts does not pay for a second process (fork + imports ~0.2 s):
        # one worker per batch_size/4 rollouts, at most ``workers``.
        n = max(1, min(self.workers, len(indices) // max(1, task.batch_size // 4), len(indices)))
        feed = _Feed(tasks, _chunks(indices, 1 if frontier else self.chunk_size), n,
                     (lambda: frontier(n)) if frontier else None)
        feed.release()
        # One pipe a worker, read as bytes (recv_bytes never unpickles): what crosses is JSON.
        pipes = [ctx.Pipe(duplex=False) for _ in range(n)]
        readers = [r for r, _ in pipes]
        harden()  # the deciding process: nothing a worker or a controller process starts may read it
        scratch = [make_scratch() if runs_domain_code(task) else None for _ in range(n)]
        pools = thread_pools()  # scanned once here, just before the fork: the workers hold the same libraries
        procs = [ctx.Process(target=_worker_main, daemon=True,
                             args=(w, task, tasks, pipes[w][1], stop, os.getpid(),
                                   [c for k, (r, s) in enumerate(pipes) for c in (r, s) if c is not pipes[w][1]],
                                   scratch[w], pools))
                 for w in range(n)]
        for p in procs:
            p.start()
        for _, sender in pipes:
            sender.close()  # the workers hold them: a dead worker's pipe then reads as closed
        watch = _Watch(procs, stop, self.stall_timeout, readers)
        expected_left = set(indices)
        try:
            while watch.running:
                if should_stop() and not stop.is_set():
                    stop.set()
                feed.release()
                message = watch.receive(0.2)
                if message is None:
                    if watch.silent():
                        break  # stuck, or told to stop and still busy: the workers are ended below
                    continue
                watch.heard()
                kind, wid, payload = message
                violation = _protocol_violation(kind, wid, payload, n, task, expected_left)
                if violation:
                    watch.fail(violation)
                    break
                if kind == _RESULT:
                    expected_left.discard(payload.index)
                    yield payload
                else:
                    watch.running.discard(wid)
                    if kind != _DONE and isinstance(payload, tuple) and payload[:1] == ("domain",):
                        watch.domain_error = watch.domain_error or str(payload[1])[:2000]
                        watch.fail(f"worker {wid}: {watch.domain_error}")
                    elif kind != _DONE:
                        watch.fail(f"worker {wid} failed: {payload}")
        finally:
            stop.set()
            _end_workers(procs, 0.0 if watch.stuck else EXIT_GRACE)
            tasks.cancel_join_thread()
            for reader in readers:
                reader.close()
            for path in scratch:
                if path is not None:
                    remove_scratch(path)
        if watch.domain_error:
            raise DomainError(watch.domain_error)
        if watch.failure:
            raise RuntimeFailure(f"expected the rollout workers to finish, got {watch.failure}; "
                                 "finished rollouts are in the ledger, continue with --resume")


class _Feed:
    """The indices handed to the workers: every chunk at once, or (with a frontier) only those
    below it, released as the evidence moves it; the workers' end markers follow the last chunk."""

    def __init__(self, tasks: Any, chunks: list[list[int]], workers: int, frontier: Callable[[], int] | None) -> None:
        self.tasks, self.chunks, self.workers, self.frontier = tasks, chunks, workers, frontier
        self.released = 0

    def release(self) -> None:
        if self.released == len(self.chunks):
            return
        limit = self.frontier() if self.frontier is not None else None
        while self.released < len(self.chunks) and (limit is None or self.chunks[self.released][0] < limit):
            self.tasks.put(self.chunks[self.released])
            self.released += 1
        if self.released == len(self.chunks):
            for _ in range(self.workers):
                self.tasks.put(None)


class _Watch:
    """The deciding process's view of its workers: which still run, the first failure (which
    tells the others to stop), and how long since any of them was heard from."""

    def __init__(self, procs: list[Any], stop: Any, stall_timeout: float, readers: list[Any]) -> None:
        self.procs, self.stop, self.stall_timeout, self.readers = procs, stop, stall_timeout, readers
        self.closed: set[int] = set()
        self.running = set(range(len(procs)))
        self.failure: str | None = None
        #: The first domain protocol error a worker reported (exit 2, not a runtime failure).
        self.domain_error: str | None = None
        self.last_message = time.monotonic()
        #: Every running worker was silent past the point of waiting (``silent()``): none is
        #: going to exit of its own accord, so they are ended without a grace.
        self.stuck = False

    def fail(self, what: str) -> None:
        self.failure = self.failure or what
        self.stop.set()

    def heard(self) -> None:
        self.last_message = time.monotonic()

    def receive(self, timeout: float) -> tuple[str, int, Any] | None:
        """The next message of any worker, decoded (a malformed one is a protocol violation, as
        a ("malformed", worker, why) message), or None after ``timeout`` seconds of silence."""
        from multiprocessing.connection import wait

        worker_of = {id(r): w for w, r in enumerate(self.readers) if w not in self.closed}
        if not worker_of:
            time.sleep(timeout)
            return None
        for ready in wait([self.readers[w] for w in worker_of.values()], timeout):
            w = worker_of[id(ready)]
            reader = self.readers[w]
            try:
                data = reader.recv_bytes(wire.MAX_MESSAGE_BYTES)
            except EOFError:  # its end closed: it exited (its last messages were read before)
                self.closed.add(w)
                continue
            except OSError:
                return ("malformed", w, f"a message over {wire.MAX_MESSAGE_BYTES} bytes")
            try:
                kind, _, payload = wire.decode(data)
            except wire.WireError as exc:
                return ("malformed", w, str(exc))
            return kind, w, payload  # the worker is the pipe it came on, not what it claims
        return None

    def silent(self) -> bool:
        """No message for 0.2 s: note dead workers; True when waiting longer is pointless (no
        rollout finished for ``stall_timeout``, or told to stop and still busy after 10 s)."""
        for w in list(self.running):
            code = exit_status(self.procs[w].pid)  # not reaped here: its group is ended at the end
            if code is not None and (w in self.closed or not self.readers[w].poll()):
                self.running.discard(w)
                self.fail(f"worker {w} died (exit code {code})")
        silent = time.monotonic() - self.last_message
        if silent > self.stall_timeout:
            self.fail(f"no rollout finished for {silent:.0f} s (a worker is stuck: a hung controller or environment?)")
            self.stuck = True
        elif self.stop.is_set() and silent > 10.0:
            self.stuck = True
        return self.stuck


def runs_domain_code(task: RolloutTask) -> bool:
    """The workers of ``task`` run a domain's code the gate cannot vouch for (a plug-in's, a
    ``gym:`` environment's): they enter the box. (A controller's user code has its own process:
    ``policies.source.runs_user_code``.)"""
    from clearance.domains.probed import ProbedDomain

    return isinstance(task.domain, ProbedDomain)


def runs_user_code(task: RolloutTask) -> bool:
    """``task`` runs code the gate cannot vouch for anywhere: its controller's or its domain's."""
    return user_code_in(task.controller, task.domain)


def user_code_in(controller: Any, domain: Any) -> bool:
    """A controller that is user code (a ``ControllerRef``) or a plug-in domain (probed)."""
    from clearance.domains.probed import ProbedDomain
    from clearance.policies.isolation import ControllerRef

    return isinstance(controller, ControllerRef) or isinstance(domain, ProbedDomain)


def _end_workers(procs: list[Any], patience: float) -> None:
    """Wait for the workers to exit (``patience`` seconds in all), SIGTERM those still running
    (``KILL_GRACE`` more), then SIGKILL each one's process group (a boxed worker and whatever it
    left running), and reap."""
    for grace, last in ((patience, False), (KILL_GRACE, True)):
        deadline = time.monotonic() + grace
        for p in procs:
            pause = EXIT_POLL[0]
            while p.pid is not None and exit_status(p.pid) is None and time.monotonic() < deadline:
                time.sleep(pause)
                pause = min(2 * pause, EXIT_POLL[1])
        for p in procs:
            if p.pid is not None and exit_status(p.pid) is None:
                (p.kill if last else p.terminate)()
    for p in procs:
        if p.pid is not None:
            end_group(p.pid)
        p.join(timeout=KILL_GRACE)
