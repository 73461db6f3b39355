"""Training progress: a rich bar on a terminal, a line every 30 s in a log, nothing with --json.

Training chatter goes to stderr: with ``--json``, stdout is one JSON object.
"""

from __future__ import annotations

import sys
import time
from typing import Any


class _NullProgress:
    # Training chatter goes to stderr: with --json, stdout is one JSON object.
    console = type("C", (), {"print": staticmethod(lambda *a, **k: print(*a, file=sys.stderr, flush=True))})()

    def __enter__(self) -> _NullProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None  # exceptions propagate

    def add_task(self, *a: Any, **k: Any) -> int:
        return 0

    def update(self, *a: Any, **k: Any) -> None:
        pass


class _LogProgress(_NullProgress):
    """For a log file (nohup): one line every ``period`` seconds."""

    def __init__(self, algo: str, total: int, period: float = 30.0) -> None:
        self.algo, self.total, self.period, self._last = algo, total, period, 0.0

    def update(self, task: Any, completed: int = 0, info: str = "", **k: Any) -> None:
        now = time.perf_counter()
        if now - self._last >= self.period:
            self._last = now
            print(f"{time.strftime('%H:%M:%S')} {self.algo} {completed}/{self.total} {info}", file=sys.stderr,
                  flush=True)


def progress_display(show: bool, cfg: Any) -> Any:
    """The display for run ``cfg``: a rich Progress (TTY), ``_LogProgress`` (a log) or nothing."""
    if not show:
        return _NullProgress()
    if not sys.stderr.isatty():
        return _LogProgress(cfg.run, cfg.timesteps)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(TextColumn(f"[bold]{cfg.run}[/]"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("{task.fields[info]}"), TimeRemainingColumn())
