"""Progress where nobody watches a terminal: one line on stderr every few seconds (CI logs).

On a TTY ``validate`` shows rich's bar; without one (a CI job, ``2> log``) it prints::

    clearance: n 40/100  S 39  F 1  q 0.8123  continue  · 14.2 rollouts/s · ETA ≤ 4 s

ETA is an upper bound: the sequential rule may stop before N_max; the last line is printed
when the campaign ends.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, TextIO

from clearance.cli.output import write

#: Seconds between two progress lines (``CLEARANCE_PROGRESS_SECONDS`` overrides; 0: every rollout).
DEFAULT_INTERVAL = 5.0


def interval_from_env() -> float:
    try:
        return max(0.0, float(os.environ.get("CLEARANCE_PROGRESS_SECONDS", DEFAULT_INTERVAL)))
    except ValueError:
        return DEFAULT_INTERVAL


class ProgressLine:
    """A campaign progress callback that prints at most one line per ``interval`` seconds."""

    def __init__(self, interval: float | None = None, stream: TextIO | None = None) -> None:
        self.interval = interval_from_env() if interval is None else interval
        self.stream = stream or sys.stderr
        self.t0 = time.monotonic()
        self.last: float | None = None
        self.latest: Any = None

    def __call__(self, p: Any) -> None:
        self.latest = p
        now = time.monotonic()
        if self.last is None or now - self.last >= self.interval:
            self.last = now
            self._print(p, now)

    def finish(self) -> None:
        """The last state, always printed (the campaign's final line)."""
        if self.latest is not None:
            self._print(self.latest, time.monotonic())

    def _print(self, p: Any, now: float) -> None:
        elapsed = max(now - self.t0, 1e-9)
        rate = p.computed / elapsed
        if p.n >= p.max_rollouts:
            eta = "done"
        elif rate > 0:
            eta = f"ETA ≤ {(p.max_rollouts - p.n) / rate:.0f} s"
        else:
            eta = "ETA —"
        q = f"{p.approval_probability:.4f}" if p.n else "—"
        write(self.stream, f"clearance: n {p.n}/{p.max_rollouts}  S {p.successes}  F {p.failures}  q {q}  "
                           f"{p.decision}  · {rate:.1f} rollouts/s · {eta}\n")


class SearchLine(ProgressLine):
    """The same cadence for a search (``falsify``, ``estimate``, ``sensitivity``)::

        clearance: falsify 300/1000 rollouts · 41 failures · 52.0 rollouts/s
    """

    def __init__(self, what: str, interval: float | None = None, stream: TextIO | None = None) -> None:
        super().__init__(interval, stream)
        self.what = what

    def __call__(self, rollouts: int, failures: int, budget: int) -> None:  # type: ignore[override]
        super().__call__((rollouts, failures, budget))

    def _print(self, p: Any, now: float) -> None:
        rollouts, failures, budget = p
        rate = rollouts / max(now - self.t0, 1e-9)
        write(self.stream, f"clearance: {self.what} {rollouts}/{budget} rollouts · {failures} failures · "
                           f"{rate:.1f} rollouts/s\n")
