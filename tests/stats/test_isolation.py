import subprocess
import sys


def test_stats_imports_only_numpy_and_scipy():
    # A fresh interpreter: importing the statistics core must not load gymnasium or torch.
    code = (
        "import sys, clearance.stats\n"
        "bad = [m for m in ('gymnasium', 'torch', 'stable_baselines3', 'Box2D', 'pygame', 'matplotlib', 'ray')"
        " if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_stats_source_imports():
    # Statically: every import in stats/ is numpy, scipy, the standard library or clearance.stats/errors.
    import ast
    import pathlib

    import clearance.stats

    allowed_roots = {"numpy", "scipy", "__future__", "clearance"}
    stdlib = set(sys.stdlib_module_names)
    for path in pathlib.Path(clearance.stats.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                root = name.split(".")[0]
                assert root in allowed_roots or root in stdlib, f"{path.name} imports {name}"
                if root == "clearance":
                    assert name.startswith(("clearance.stats", "clearance.errors")), f"{path.name} imports {name}"
