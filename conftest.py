"""Collection over the whole tree: ``tests/`` and the doctests of ``src/`` (``--doctest-modules``)."""

from __future__ import annotations

from fnmatch import fnmatch
from pathlib import Path

import pytest


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """A module that is neither a test module nor holds a doctest is not imported to look for
    one. ``--doctest-modules`` imported every module of the package and of ``tests/``: that
    pulled torch, SB3 and Ray into every pytest worker before the first test (seconds of
    collection each), and a campaign run in process forks its workers from the pytest worker,
    where a fork of a process holding torch costs several times one that does not."""
    if collection_path.suffix != ".py" or collection_path.name == "conftest.py":
        return None
    if any(fnmatch(collection_path.name, pattern) for pattern in config.getini("python_files")):
        return None
    try:
        text = collection_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None  # collected as before: pytest says what is wrong with it
    return None if ">>>" in text else True
