"""How the ledger writes values: canonical JSON (equal objects, equal text — the chain and
identity comparisons rely on it) and UTC timestamps."""

from __future__ import annotations

import datetime as _dt
import json
from typing import Any

from clearance._json import json_default


def canonical_json(obj: Any) -> str:
    """Key-sorted compact JSON: equal objects, equal text (identity comparisons rely on it)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=json_default)


def now() -> str:
    """The current UTC time to the second, ISO 8601."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
