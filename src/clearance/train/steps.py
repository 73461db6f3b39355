"""Step counts as people write them: ``10M``, ``2.5e6``, ``500k``, ``1000000``."""

from __future__ import annotations

import json
import math
import re
from typing import Any

from clearance.errors import InvalidInputError, expected

_SUFFIX = {"": 1, "k": 1_000, "m": 1_000_000, "g": 1_000_000_000}


def parse_steps(text: str, what: str = "a step count") -> int:
    """Parse a positive whole number of steps.

    >>> parse_steps("10M"), parse_steps("2.5e6"), parse_steps("500k"), parse_steps("1_000")
    (10000000, 2500000, 500000, 1000)
    """
    s = str(text).strip().replace("_", "").replace(",", "")
    m = re.fullmatch(r"(\d+(?:\.\d*)?(?:[eE][+]?\d+)?)([kKmMgG]?)", s)
    if not m:
        raise InvalidInputError(expected(f"{what} like 10M, 2.5e6 or 500k", text))
    value = float(m.group(1)) * _SUFFIX[m.group(2).lower()]
    if not math.isfinite(value) or value != math.floor(value) or value <= 0:
        raise InvalidInputError(expected(f"{what}: a positive whole number", text))
    return int(value)


def format_steps(n: int) -> str:
    """``1000000`` → ``1M``; ``1500000`` → ``1.5M``; ``20000`` → ``20k``."""
    for unit, size in (("M", 1_000_000), ("k", 1_000)):
        if n >= size and n % (size // 10 or 1) == 0:
            v = n / size
            return f"{v:g}{unit}"
    return str(n)


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` hyperparameter overrides; VALUE is JSON where it parses, else a string.

    >>> parse_overrides(["ent_coef=0.001", "net_arch=[128, 128]", "activation=relu"])
    {'ent_coef': 0.001, 'net_arch': [128, 128], 'activation': 'relu'}
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InvalidInputError(expected("a hyperparameter override KEY=VALUE", item))
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out
