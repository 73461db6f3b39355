"""The one JSON fallback encoder: numpy scalars and arrays, paths (``json.dumps(default=…)``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

#: Version of every ``--json`` object's shape (``clearance/schemas/output-v1.json``).
SCHEMA_VERSION = 1


def json_default(obj: Any) -> Any:
    """What ``json`` cannot encode by itself, as it should appear: numbers, lists, path text."""
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")
