"""SB3 zips as another library version (or a hand) would have written them: the same members,
the ``data`` JSON edited."""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any


def with_data(src: Path, out: Path, edit: Callable[[dict[str, Any]], None]) -> Path:
    """``src`` copied to ``out`` with ``edit`` applied to its parsed ``data`` (in place)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w") as zout:
        for item in zin.infolist():
            blob = zin.read(item.filename)
            if item.filename == "data":
                payload = json.loads(blob)
                edit(payload)
                blob = json.dumps(payload).encode()
            zout.writestr(item, blob)
    return out
