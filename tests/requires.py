"""Skip marks for the optional libraries, found without importing them.

``pytest.importorskip`` at a module's top imports the library when the module is collected: torch,
SB3 or Ray then sit in every pytest worker from the first test on, and a campaign run in process
forks its workers from the pytest worker, where a fork of a process holding torch costs several
times one that does not. A module marked with ``requires`` imports the library only in its tests.
"""

from __future__ import annotations

import importlib.util

import pytest


def requires(*modules: str) -> pytest.MarkDecorator:
    """Skip unless every one of ``modules`` (top-level names) is installed."""
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    return pytest.mark.skipif(bool(missing), reason=f"needs {', '.join(missing)} (an optional extra)")
