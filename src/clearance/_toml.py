"""Reading a TOML configuration file with house errors. Imports only ``clearance.errors``."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from clearance.errors import ConfigError, expected


def read_toml(path: str | Path, what: str, allowed_keys: set[str]) -> dict[str, Any]:
    """Parse ``path``; refuse an unreadable file, invalid TOML or a top-level key not in ``allowed_keys``."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(expected(f"a readable {what} file", f"{path} ({exc.__class__.__name__})")) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(expected(f"a valid TOML {what} file", f"{path}: {exc}")) from None
    except RecursionError:
        raise ConfigError(expected(f"a {what} file nested a reasonable depth", str(path))) from None
    unknown = sorted(set(data) - allowed_keys)
    if unknown:
        raise ConfigError(expected(f"only the keys {', '.join(sorted(allowed_keys))} in a {what} file", unknown[0]))
    return data
