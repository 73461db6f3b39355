"""The benches under bench/ are run by hand (CONTRIBUTING.md), not by the suite; what they import
from clearance is checked here, so a rename inside the package cannot leave a bench that no
longer starts (bench/design.py imported a helper that had moved, and nobody saw)."""

import ast
import importlib
import importlib.util
from pathlib import Path

import pytest

BENCHES = sorted((Path(__file__).resolve().parents[1] / "bench").glob("*.py"))


def _is_submodule(package, name):
    return hasattr(package, "__path__") and importlib.util.find_spec(f"{package.__name__}.{name}") is not None


@pytest.mark.parametrize("bench", BENCHES, ids=[b.stem for b in BENCHES])
def test_what_a_bench_imports_from_clearance_exists(bench):
    missing = []
    for node in ast.walk(ast.parse(bench.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "clearance":
            module = importlib.import_module(node.module)
            missing += [f"{node.module}.{a.name}" for a in node.names
                        if not hasattr(module, a.name) and not _is_submodule(module, a.name)]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "clearance" and importlib.util.find_spec(alias.name) is None:
                    missing.append(alias.name)
    assert missing == []


def test_there_are_benches():
    assert len(BENCHES) >= 10
