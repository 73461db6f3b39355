"""The Backend protocol: where a campaign's rollouts run (local worker processes, Ray).

A backend computes any subset of a campaign's rollout indices and yields each result as
it finishes, in any order; the campaign re-orders them. It stops early when
``should_stop()`` turns true (the rule decided), and raises ``RuntimeFailure`` when its
workers die or no rollout finishes for ``stall_timeout`` seconds — for every backend, so
``--stall-timeout`` means the same on both.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Protocol, runtime_checkable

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
