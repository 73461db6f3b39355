"""Imports flow downward only (DESIGN.md, layers); cli.py alone imports everything."""

import ast
import pathlib

import clearance

RANK = {
    "errors": 0, "_imports": 0, "_toml": 0, "_files": 0, "_json": 0, "_format": 0, "_child": 0, "_box": 0, "_machine": 0,
    "_spawned": 0,
    "stats": 1, "safety": 1, "conditions": 1,
    "evidence": 2, "rulefile": 2,
    "domains": 3,
    "policies": 4,
    "rollout": 5,
    "train": 6,
    "campaign": 7, "replay": 7, "audit": 7,
    # One pipeline for every command: inputs resolved from plain values (the CLI and the API alike).
    "runs": 7.8,
    # Searches run campaigns of their own (falsify, estimate, sensitivity); the study runs them.
    "search": 7.5,
    "study": 8, "api": 8, "integrations": 9,
    "report": 9,
    "cli": 10, "__main__": 11,
    # The package facade re-exports the API lazily (PEP 562); layers import only errors and
    # __version__ from it, which the check below ignores (``from clearance import …``).
    "__init__": 11,
}
ROOT = pathlib.Path(clearance.__file__).parent


def layer_of(parts):
    return parts[0].removesuffix(".py")


def test_no_upward_imports():
    problems = []
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT).parts
        here = layer_of(rel)
        if here not in RANK:
            problems.append(f"{path}: unknown layer {here}")
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("clearance."):
                target = node.module.split(".")[1]
            elif isinstance(node, ast.Import):
                targets = [a.name.split(".")[1] for a in node.names if a.name.startswith("clearance.")]
                target = targets[0] if targets else None
            else:
                continue
            if target is None or target == here:
                continue
            if RANK.get(target, 99) > RANK[here] or (RANK[target] == RANK[here] and here not in ("__init__",)):
                if not (RANK[target] == 0):
                    problems.append(f"{'/'.join(rel)} imports clearance.{target}")
    assert problems == []


def test_architecture_md_lists_every_layer_at_its_rank():
    """ARCHITECTURE.md's layer table is this test's RANK: a layer added or moved is documented."""
    import re

    text = (ROOT.parents[1] / "ARCHITECTURE.md").read_text()
    documented = {}
    for rank, names in re.findall(r"^\| (\d+(?:\.\d+)?) \| ([^|]+) \|", text, re.M):
        for name in re.findall(r"`([^`]+)`", names):
            documented[name.strip("/").removesuffix(".py")] = float(rank)
    assert documented == {k: float(v) for k, v in RANK.items()}
