"""No import circle in the package (issue 32): the graph of which module imports which — at
module level and inside functions alike, since a deferred import is still a dependency —
has no cycle. Imports under ``if TYPE_CHECKING:`` are annotations only and are left out; so
is the implicit import of a module's parent packages (a package's ``__init__`` re-exports
its modules by design)."""

import ast
import pathlib

import clearance

ROOT = pathlib.Path(clearance.__file__).parent


def module_name(path):
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in ROOT.rglob("*.py")}


def _imported(node):
    """The clearance modules an import statement names (a name imported from a package is its
    module when it is one; a compiled extension is a leaf and names nothing here)."""
    if isinstance(node, ast.Import):
        return {a.name for a in node.names if a.name in MODULES}
    if not (isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("clearance")):
        return set()
    found = set()
    package_dir = ROOT.parent / node.module.replace(".", "/")
    for alias in node.names:
        full = f"{node.module}.{alias.name}"
        if full in MODULES:
            found.add(full)
        elif not (any(package_dir.glob(f"{alias.name}.*.so")) or (package_dir / f"{alias.name}.c").is_file()):
            # an attribute of the module itself (an extension, built or not where no compiler is, is a leaf)
            found.add(node.module)
    return {m for m in found if m in MODULES}


def imports_of(tree):
    out = set()

    def visit(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                for other in child.orelse:
                    visit_statement(other)
                continue
            visit_statement(child)

    def visit_statement(child):
        out.update(_imported(child))
        visit(child)

    visit(tree)
    return out


def cycles(graph):
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, found, counter = {}, {}, set(), [], [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_the_package_has_no_import_circle():
    graph = {m: imports_of(ast.parse(p.read_text())) - {m} for m, p in MODULES.items()}
    assert cycles(graph) == []


def test_the_cycle_finder_finds_a_circle_through_a_deferred_import():
    """The check can fail: two modules that import each other, one of them inside a function."""
    a = ast.parse("from clearance.evidence import ledger\n")
    b = ast.parse("def f():\n    from clearance.evidence.schema import check_format\n")
    graph = {"clearance.evidence.schema": imports_of(a) | {"clearance.evidence.ledger"},
             "clearance.evidence.ledger": imports_of(b)}
    assert cycles(graph) == [["clearance.evidence.ledger", "clearance.evidence.schema"]]
    hidden = ast.parse("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from clearance.evidence.ledger import L\n")
    assert imports_of(hidden) == set()


def test_the_report_renders_only():
    """No module of ``report/`` imports what simulates or decides (issue 32): stills arrive as images
    made by ``runs/stills.py``, campaigns are read from the ledger."""
    simulating = ("clearance.replay", "clearance.rollout", "clearance.campaign", "clearance.runs.stills",
                  "clearance.search.runner", "clearance.audit")
    found = {m: sorted(t for t in imports_of(ast.parse(p.read_text())) if t.startswith(simulating))
             for m, p in MODULES.items() if m.startswith("clearance.report")}
    assert {m: t for m, t in found.items() if t} == {}


def _public(module, name):
    """A name is public where a package's ``__init__`` exports it (``__all__``), or at the top level."""
    import importlib

    if module == "clearance":
        return name in clearance.__all__
    path = ROOT.parent / module.replace(".", "/")
    if not (path / "__init__.py").is_file():
        return False  # a module inside a package: an implementation, however importable
    return name in getattr(importlib.import_module(module), "__all__", ())


def test_the_examples_import_only_public_names():
    """What a user copies from ``examples/`` keeps working: it names only what the packages export."""
    private = []
    for path in sorted((ROOT.parents[1] / "examples").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "clearance":
                private += [f"{path.name}: {node.module}.{a.name}" for a in node.names if not _public(node.module, a.name)]
            elif isinstance(node, ast.Import):
                private += [f"{path.name}: {a.name}" for a in node.names if a.name.startswith("clearance.")]
    assert private == []
