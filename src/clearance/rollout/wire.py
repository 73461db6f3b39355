"""What a worker sends the deciding process: JSON in a fixed shape, never a pickle.

A worker runs domain code (the simulator, a plug-in domain's step); if its messages were
pickles, that code could put one on the pipe whose unpickling runs in the deciding process
(an ``os._exit(0)`` there is the gate's exit 0). So a message is bytes of JSON — numbers,
short strings, lists and mappings of them — checked field by field into a ``RolloutResult``
before anything reads it. JSON keeps every float bit for bit (``repr`` round-trips, ``-0.0``,
``NaN`` and ``±Infinity`` included), and the ledger stores the same values as JSON anyway.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from clearance.evidence.records import RolloutResult

RESULT, DONE, FAILED = "result", "done", "failed"
#: The largest message a worker may send (a rollout's record and conditions are a few KiB).
MAX_MESSAGE_BYTES = 16 << 20
#: The longest string a message may carry (an error message, a condition's text value).
MAX_TEXT = 20_000

_FIELDS = tuple(f.name for f in dataclasses.fields(RolloutResult))  # the record's own fields, one source


class WireError(ValueError):
    """A message no honest worker sends (the deciding process ends the campaign, exit 4)."""


def encode(kind: str, worker: int, payload: Any = None) -> bytes:
    if isinstance(payload, RolloutResult):
        payload = {name: getattr(payload, name) for name in _FIELDS}
    return json.dumps([kind, worker, payload], separators=(",", ":"), default=_plain).encode()


def _plain(value: Any) -> Any:
    """numpy scalars and tuples a domain may leave in a record, as the ledger's JSON keeps them."""
    if hasattr(value, "item") and callable(value.item):
        return value.item()
    if isinstance(value, (tuple, set, frozenset)):
        return list(value)
    raise TypeError(f"not a plain value: {type(value).__name__}")


def decode(data: bytes) -> tuple[str, int, Any]:
    """(kind, worker, payload) of a message; a ``RolloutResult`` for a result. WireError otherwise."""
    try:
        kind, worker, payload = json.loads(data.decode())
    except (ValueError, TypeError, UnicodeDecodeError):
        raise WireError("a message that is not the JSON of [kind, worker, payload]") from None
    if kind not in (RESULT, DONE, FAILED) or type(worker) is not int:
        raise WireError(f"a message of kind {str(kind)[:40]!r}")
    if kind == RESULT:
        return kind, worker, _result(payload)
    if kind == FAILED:
        if isinstance(payload, list) and len(payload) == 2 and payload[0] == "domain" and isinstance(payload[1], str):
            return kind, worker, ("domain", payload[1][:MAX_TEXT])
        if not isinstance(payload, str):
            raise WireError("a failure that is not a message")
        return kind, worker, payload[:MAX_TEXT]
    return kind, worker, None


def check_result(result: Any) -> RolloutResult:
    """``result`` (a RolloutResult from any backend) checked as the wire checks what it decodes."""
    if not isinstance(result, RolloutResult):
        raise WireError(f"a {type(result).__name__}, not a rollout result")
    return _result({k: getattr(result, k) for k in _FIELDS})


def _result(p: Any) -> RolloutResult:
    if not isinstance(p, dict) or set(p) != set(_FIELDS):
        raise WireError("a result without exactly the fields of a rollout")
    ints = all(type(p[k]) is int for k in ("index", "seed", "length"))
    if not ints or p["index"] < 0 or p["length"] < 0 or type(p["safe"]) is not bool:
        raise WireError("a result whose index, seed, length or safe flag is not what it must be")
    if not (_number(p["reward"]) and _number(p["wall_seconds"]) and _text(p["end_reason"])):
        raise WireError("a result whose reward, wall time or end reason is not a number or a short text")
    if p["error"] is not None and not _text(p["error"]):
        raise WireError("a result whose error is not a short text")
    if not (_mapping(p["record"], lambda v: v is None or type(v) is bool or _number(v))
            and _mapping(p["flags"], lambda v: type(v) is bool)
            and _mapping(p["conditions"], _value) and _mapping(p["extra"], _value)):
        raise WireError("a result whose record, flags, conditions or extra are not mappings of plain values")
    if p["safe"] != all(p["flags"].values()):
        raise WireError("a result whose safe flag is not all of its constraint flags")
    return RolloutResult(**p)


def _number(v: Any) -> bool:
    return type(v) in (int, float)  # bool is not a number here; NaN and ±inf are floats the record may hold


def _text(v: Any) -> bool:
    return isinstance(v, str) and len(v) <= MAX_TEXT


def _value(v: Any, depth: int = 0) -> bool:
    """A plain JSON value: a number, a short text, a bool, None, or lists and mappings of them."""
    if v is None or type(v) in (bool, int, float):
        return True
    if isinstance(v, str):
        return len(v) <= MAX_TEXT
    if depth < 8 and isinstance(v, list):
        return all(_value(x, depth + 1) for x in v)
    if depth < 8 and isinstance(v, dict):
        return all(isinstance(k, str) and _value(x, depth + 1) for k, x in v.items())
    return False


def _mapping(v: Any, ok: Any) -> bool:
    return isinstance(v, dict) and all(isinstance(k, str) and len(k) <= MAX_TEXT and ok(v_) for k, v_ in v.items())
