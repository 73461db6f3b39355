"""Reading a TOML configuration file with house errors. Imports only ``clearance.errors`` and ``_files``."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from clearance._files import read_input_text
from clearance.errors import ConfigError, expected


def read_toml(path: str | Path, what: str, allowed_keys: set[str]) -> dict[str, Any]:
    """Parse ``path``; refuse an unreadable file, invalid TOML or a top-level key not in ``allowed_keys``."""
    path = Path(path)
    text = read_input_text(path, f"{what} file", error=ConfigError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(expected(f"a valid TOML {what} file", f"{path}: {exc}")) from None
    except RecursionError:
        raise ConfigError(expected(f"a {what} file nested a reasonable depth", str(path))) from None
    _check_numbers(data, path)
    unknown = sorted(set(data) - allowed_keys)
    if unknown:
        raise ConfigError(expected(f"only the keys {', '.join(sorted(allowed_keys))} in a {what} file", unknown[0]))
    return data


def _check_numbers(value: Any, path: Path, where: str = "") -> None:
    """Refuse an integer no float can hold (TOML integers are unbounded: 10**400 parses)."""
    if isinstance(value, dict):
        for k, v in value.items():
            _check_numbers(v, path, f"{where}.{k}" if where else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_numbers(v, path, f"{where}[{i}]")
    elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > 2 ** 63:
        raise ConfigError(expected(f"a number of a reasonable size for {where} in {path}",
                                   f"an integer of {len(str(abs(value)))} digits"))
