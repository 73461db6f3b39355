"""Field outcomes: one episode a line, as they arrive (``clearance monitor``, ``--real-outcomes``).

One grammar, two spellings, told apart by the first line that is not blank:

- JSON Lines: ``{"safe": true}``, optionally ``"episode": 17`` (an id, increasing) and the
  operating condition, as ``"zeta": {"wind_power": 12.5}`` or flat ``"zeta.wind_power": 12.5``;
- CSV with a header naming a ``safe`` column (``true``/``false``/``1``/``0``), optionally an
  ``episode`` column and ``zeta.NAME`` columns.

Other fields are ignored, so what ``clearance ledger L --export rows.jsonl`` (or ``.csv``) writes
is read as it is: a campaign run under other conditions can stand in for the field.

Anything else is one line, exit 2, naming the line.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import IO

from clearance.errors import InvalidInputError, expected

__all__ = ["MAX_LINE", "FieldOutcome", "bounded_lines", "read_field_outcomes"]

#: The longest line read (a source without newlines, ``/dev/zero`` say, is refused, not buffered).
MAX_LINE = 65_536

ZETA = "zeta."
_TRUE = {"true": True, "1": True, "false": False, "0": False}


@dataclass(frozen=True)
class FieldOutcome:
    #: The line it came from (1-based), for messages.
    line: int
    safe: bool
    #: The episode's own id when the source gives one (a restart skips ids already counted).
    episode: int | None = None
    zeta: dict[str, float | bool | str] = field(default_factory=dict)


def _bad(line: int, what: str, got: object) -> InvalidInputError:
    text = repr(got)
    return InvalidInputError(expected(f"{what} (field outcomes, line {line})", text if len(text) <= 80 else text[:77] + "…"))


def _safe(value: object, line: int) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, int) and value in (0, 1):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in _TRUE:
        return _TRUE[value.strip().lower()]
    raise _bad(line, "safe to be true or false (or 1 / 0)", value)


def _episode(value: object, line: int) -> int | None:
    if value is None or value == "":
        return None
    if isinstance(value, str) and value.strip().isdigit():
        return int(value)
    if isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        return value
    raise _bad(line, "episode to be an integer ≥ 0", value)


def _zeta(items: Iterable[tuple[str, object]], line: int) -> dict[str, float | bool | str]:
    """ζ as the ledger holds it: finite numbers, booleans (``enable_wind``) and short names; a CSV
    cell is a number where it reads as one."""
    zeta: dict[str, float | bool | str] = {}
    for name, value in items:
        if isinstance(value, str):
            text = value
            try:
                value = float(text)
            except ValueError:
                if len(text) > 80:
                    raise _bad(line, f"zeta.{name} to be a number, a boolean or a short name", text) from None
                zeta[str(name)] = text
                continue
        if isinstance(value, bool):
            zeta[str(name)] = value
        elif isinstance(value, (int, float)) and math.isfinite(value):
            zeta[str(name)] = float(value)
        else:
            raise _bad(line, f"zeta.{name} to be a number, a boolean or a short name", value)
    return zeta


def _from_json(text: str, line: int) -> FieldOutcome:
    try:
        obj = json.loads(text)
    except (ValueError, RecursionError):
        raise _bad(line, "a JSON object per line", text) from None
    if not isinstance(obj, dict) or "safe" not in obj:
        raise _bad(line, 'a JSON object with a "safe" field', obj)
    zeta = obj.get("zeta") or {}
    if not isinstance(zeta, dict):
        raise _bad(line, "zeta to be an object of numbers", zeta)
    items = [*zeta.items(), *((k[len(ZETA):], v) for k, v in obj.items() if k.startswith(ZETA))]
    return FieldOutcome(line, _safe(obj["safe"], line), _episode(obj.get("episode"), line), _zeta(items, line))


def _from_csv(lines: Iterator[tuple[int, str]], header_line: int, header: str) -> Iterator[FieldOutcome]:
    names = [h.strip() for h in next(csv.reader([header]))]
    if "safe" not in names:
        raise _bad(header_line, "a CSV header naming a safe column (or JSON Lines)", header.strip())
    for line, text in lines:
        values = next(csv.reader([text]))
        if len(values) != len(names):
            raise _bad(line, f"{len(names)} CSV fields", text.strip())
        row = dict(zip(names, values))
        zeta = [(k[len(ZETA):], v) for k, v in row.items() if k.startswith(ZETA)]
        yield FieldOutcome(line, _safe(row["safe"], line), _episode(row.get("episode"), line), _zeta(zeta, line))


def bounded_lines(stream: IO[str]) -> Iterator[str]:
    """The lines of ``stream`` as they arrive, each read with a bound (``readline(MAX_LINE + 1)``)."""
    while True:
        line = stream.readline(MAX_LINE + 1)
        if not line:
            return
        if len(line) > MAX_LINE:
            raise InvalidInputError(expected(f"field-outcome lines of ≤ {MAX_LINE} characters", f"{len(line)}+"))
        yield line


def read_field_outcomes(lines: Iterable[str]) -> Iterator[FieldOutcome]:
    """Parse field outcomes lazily, one line at a time (a pipe is read as it is written)."""
    numbered = ((i, text) for i, text in enumerate(lines, 1) if text.strip())
    for line, text in numbered:
        if text.lstrip().startswith("{"):
            yield _from_json(text, line)
            yield from (_from_json(t, k) for k, t in numbered)
        else:
            yield from _from_csv(numbered, line, text)
        return
