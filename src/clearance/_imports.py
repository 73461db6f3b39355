"""Importing a user's module (a controller or a domain factory). Imports nothing else."""

from __future__ import annotations

import importlib
import os
import sys
from types import ModuleType


def import_user_module(module_name: str) -> ModuleType:
    """Import a user's module as ``python -m`` would: the working directory is on the path."""
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)
    return importlib.import_module(module_name)
