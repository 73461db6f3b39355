"""The Backend protocol: where a campaign's rollouts run (local worker processes, Ray).

A backend computes any subset of a campaign's rollout indices and yields each result as
it finishes, in any order; the campaign re-orders them. It stops early when
``should_stop()`` turns true (the rule decided), and raises ``RuntimeFailure`` when its
workers die or no rollout finishes for ``stall_timeout`` seconds — for every backend, so
``--stall-timeout`` means the same on both.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Protocol, runtime_checkable

from clearance.evidence.records import RolloutResult
from clearance.rollout.engine import RolloutTask


@runtime_checkable
class Backend(Protocol):
    #: ``local`` or ``ray`` (recorded nowhere: evidence does not depend on it).
    name: str
    #: Seconds without a finished rollout before the backend gives up (a stuck worker).
    stall_timeout: float

    def run(self, task: RolloutTask, indices: Sequence[int], should_stop: Callable[[], bool]
            ) -> Iterator[RolloutResult]:
        """Yield the results of ``indices`` as they finish; stop early once ``should_stop()``."""
        ...


def checked_results(results: Iterable[Any], indices: Sequence[int],
                    seed_of: Callable[[int], int] | None = None) -> Iterator[RolloutResult]:
    """Every backend's results, checked in one place before anything is committed: each a rollout
    of the shape the wire admits (``wire.check_result``: types, sizes, safe = all flags), of an
    index that was asked for and not given before, and — with ``seed_of`` — of the seed the seed
    tree gives that index. A backend that breaks this (a Ray worker's pickle is not the local
    wire's JSON) ends the run: exit 4, nothing of it committed."""
    from clearance.errors import RuntimeFailure, expected
    from clearance.rollout.wire import WireError, check_result

    wanted, seen = set(indices), set()
    for raw in results:
        try:
            result = check_result(raw)
        except WireError as exc:
            raise RuntimeFailure(expected("rollout results from the backend", str(exc))) from None
        if result.index not in wanted or result.index in seen:
            what = "given twice" if result.index in seen else "not asked for"
            raise RuntimeFailure(expected("one result per rollout asked for", f"rollout {result.index} {what}"))
        if seed_of is not None and result.seed != seed_of(result.index):
            raise RuntimeFailure(expected(f"rollout {result.index} on the seed its index gives",
                                          f"seed {result.seed}"))
        seen.add(result.index)
        yield result
