"""The house's rules, checked on the tree (issue 19): no import circle — counting the imports
hidden inside functions — and no private name (``_x``) taken from another module."""

from __future__ import annotations

import ast
from pathlib import Path

import spidercal

PACKAGE = Path(spidercal.__file__).parent


def _module(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def survey(root: Path) -> tuple[dict[str, set[str]], list[str]]:
    """(module → the package's modules it imports, anywhere in it; the private names it takes
    from another module, as ``module: name``)."""
    modules = {_module(p, root): p for p in root.rglob("*.py")}
    top = root.name
    edges: dict[str, set[str]] = {m: set() for m in modules}
    private: list[str] = []
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        bound: dict[str, str] = {}  # a local name → the module it is
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module != "__future__":
                if node.level:
                    base = package[: len(package) - (node.level - 1)] if node.level > 1 else package
                    target = ".".join(base + ([node.module] if node.module else []))
                elif (node.module or "").split(".")[0] == top:
                    target = node.module
                else:
                    continue
                for alias in node.names:
                    full = f"{target}.{alias.name}"
                    if full in modules:
                        edges[name].add(full)
                        bound[alias.asname or alias.name] = full
                        continue
                    if target in modules and target != name:
                        edges[name].add(target)
                    if alias.name.startswith("_") and not alias.name.startswith("__"):
                        private.append(f"{name}: from {target} import {alias.name}")
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in modules:
                        edges[name].add(alias.name)
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in bound
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                private.append(f"{name}: {node.value.id}.{node.attr}")
    return edges, sorted(set(private))


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_no_import_circles_not_even_through_imports_inside_functions():
    edges, _ = survey(PACKAGE)
    assert len(edges) > 80  # the whole package was read
    assert circles(edges) == []


def test_no_private_name_is_taken_from_another_module():
    _, private = survey(PACKAGE)
    assert private == []


def test_the_survey_finds_a_circle_and_a_private_name(tmp_path):
    """The checks above can fail: a package with a circle through a function-local import, and a
    private helper taken from a sibling (as profile/save ⇄ inplace and gait.ticks._joint_angles were)."""
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "a.py").write_text("from .b import _helper\n")
    (pkg / "sub" / "b.py").write_text("def _helper():\n    from . import a\n    return a\n")
    (pkg / "c.py").write_text("from .sub import b\nx = b._helper\n")
    edges, private = survey(pkg)
    assert circles(edges) == [["pkg.sub.a", "pkg.sub.b"]]
    assert private == ["pkg.c: b._helper", "pkg.sub.a: from pkg.sub.b import _helper"]


def test_nothing_outside_the_rig_reaches_into_its_gate():
    """Callers ask the rig (``Rig.spec``, ``Rig.target_of_pulse``), not ``rig.gate`` behind it."""
    import re

    reach = re.compile(r"\brig\.gate\b")
    assert reach.search("spec = self.rig.gate.joints[servo]")
    found = [f"{p.relative_to(PACKAGE)}:{k}" for p in sorted(PACKAGE.rglob("*.py")) if p.name != "rig.py"
             for k, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if reach.search(line)]
    assert found == []


def test_the_drawn_exception_tree_names_every_error_class():
    """errors.py draws the tree; every SpidercalError subclass the package defines is in it."""
    import importlib

    from spidercal.errors import SpidercalError

    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name != "__main__.py":
            importlib.import_module(_module(path, PACKAGE))  # every class defined, whoever imports it
    drawn = (PACKAGE / "errors.py").read_text(encoding="utf-8").split('"""')[1]
    missing, todo = [], list(SpidercalError.__subclasses__())
    while todo:
        cls = todo.pop()
        todo += cls.__subclasses__()
        if cls.__module__.startswith("spidercal") and cls.__name__ not in drawn:
            missing.append(f"{cls.__module__}.{cls.__name__}")
    assert missing == []
