"""Importing a user's module (a controller or a domain factory). Imports only clearance.errors."""

from __future__ import annotations

import importlib
import os
import sys
from types import ModuleType
from typing import Any

from clearance.errors import InvalidInputError, expected


def import_user_module(module_name: str) -> ModuleType:
    """Import a user's module as ``python -m`` would: the working directory is on the path."""
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)
    return importlib.import_module(module_name)


def import_attribute(spec: str, what: str, error: type[InvalidInputError] = InvalidInputError) -> tuple[ModuleType, Any]:
    """``module:attr`` → (module, attribute), with one-line errors for either part missing."""
    module_name, _, attr = spec.partition(":")
    try:
        module = import_user_module(module_name)
    except Exception as exc:  # an ImportError, or whatever the user's module raised at import
        raise error(expected(f"an importable {what} module", f"{module_name} ({exc.__class__.__name__}: {exc})")) from None
    obj = getattr(module, attr, None)
    if obj is None or not callable(obj) and not hasattr(obj, "act"):
        raise error(expected(f"a callable {attr!r} in module {module_name}", type(obj).__name__ if obj else "nothing"))
    return module, obj


def optional_import(module_name: str, purpose: str, extra: str | None,
                    error: type[InvalidInputError] = InvalidInputError) -> ModuleType:
    """Import an optional dependency, or refuse in one line naming what needs it and how to get it.

    Args:
        module_name: the module, e.g. ``"pyarrow.parquet"`` (its package is returned: ``pyarrow``).
        purpose: what needs it, e.g. ``"a .parquet export"``.
        extra: the clearance extra that installs it (``"parquet"``), or None when none does.
        error: the ``ClearanceError`` to raise (``ControllerLoadError`` where a controller needs it).

    Returns:
        The top-level package of ``module_name``.

    Raises:
        error: the module (or one it imports) is not installed.
    """
    try:
        importlib.import_module(module_name)
    except ImportError as exc:
        how = f" (pip install 'clearance[{extra}]')" if extra else ""
        raise error(expected(f"{module_name.partition('.')[0]} installed for {purpose}{how}",
                             f"no module {exc.name or module_name}")) from None
    return sys.modules[module_name.partition(".")[0]]
