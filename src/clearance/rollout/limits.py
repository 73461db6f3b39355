"""How much a run may ask of the machine: workers and batch sizes, checked once for every run.

A typo (``--batch-size 1000000000``, ``--workers 0``) is refused in one line before any work,
not met as an allocation failure (exit 4) minutes later.
"""

from __future__ import annotations

from clearance.errors import InvalidInputError, expected

#: Worker processes one run may start.
MAX_WORKERS = 1024
#: Environments one worker steps together (each holds a simulator: thousands already cost GiB).
MAX_BATCH_SIZE = 4096


def check_workers(workers: object) -> int | None:
    return _check("workers", workers, MAX_WORKERS)


def check_batch_size(batch_size: object) -> int | None:
    return _check("batch size", batch_size, MAX_BATCH_SIZE)


def _check(what: str, value: object, most: int) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not hasattr(value, "__index__") or not 1 <= int(value) <= most:
        raise InvalidInputError(expected(f"{what} in 1 … {most}", value))
    return int(value)
