"""Writing a distribution back as the conditions TOML ``load_distribution_toml`` reads.

Floats are written with ``repr`` (the shortest text that reads back to the same double), so
a written file loads to exactly the distribution it came from.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

from clearance.conditions.distribution import ConditionDistribution


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int):
        return repr(float(v))
    if isinstance(v, dict):
        (kind, args), = v.items()
        return "{" + f"{kind} = [" + ", ".join(_value(float(a)) for a in args) + "]}"
    raise TypeError(f"cannot write {v!r} as a condition")  # pragma: no cover — describe() gives only these


def conditions_toml(dist: ConditionDistribution, comment: str = "") -> str:
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines.append(f"name = {json.dumps(dist.name)}")
    lines.append("")
    lines.append("[conditions]")
    for k, v in dist.describe()["parameters"].items():
        lines.append(f"{k} = {_value(v)}")
    return "\n".join(lines) + "\n"


def write_conditions_toml(path: Path, dist: ConditionDistribution, comment: str = "") -> Path:
    """Write atomically (a temporary file renamed over the target: never half a file)."""
    text = conditions_toml(dist, comment)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
