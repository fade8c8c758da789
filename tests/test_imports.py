"""armrl's import graph, read from the source, has no cycle.

Every ``import`` and ``from ... import`` counts, inside functions too (they run when the function
does): ``from armrl.x import y`` is an import of ``armrl.x.y`` where that is a module and of
``armrl.x`` otherwise; relative imports are resolved against the importing module's package;
importing ``armrl.a.b`` also runs the package ``armrl.a`` (unless the importer lives inside it,
where it is already running). A string ``"armrl.x:name"`` is a lazy reference (the job registry's
runners and plotters, resolved on use) and counts as an import of ``armrl.x``.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
REFERENCE = re.compile(r"^(armrl(?:\.\w+)+):\w+(?:\.\w+)*$")


def modules(root: Path = SRC) -> dict[str, Path]:
    """Module name -> file, for every module of the package (a package is its __init__)."""
    found = {}
    for path in sorted((root / "armrl").rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _ancestors(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _in_type_checking(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> bool:
    while node in parents:
        node = parents[node]
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            return True
    return False


def imports_of(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The armrl modules that importing (and running every function of) ``name`` imports."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets: set[str] = set()

    def module_of(dotted: str) -> str | None:  # the longest prefix that is an armrl module
        parts = dotted.split(".")
        while parts and ".".join(parts) not in known:
            parts.pop()
        return ".".join(parts) or None

    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            match = REFERENCE.match(node.value)
            if match and module_of(match[1]):
                targets.add(module_of(match[1]))
            continue
        if not isinstance(node, ast.Import | ast.ImportFrom) or _in_type_checking(node, parents):
            continue
        if isinstance(node, ast.Import):
            targets.update(filter(None, (module_of(alias.name) for alias in node.names)))
            continue
        if node.level:
            base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
            dotted = ".".join([*base, node.module] if node.module else base)
        else:
            dotted = node.module or ""
        if not (dotted == "armrl" or dotted.startswith("armrl.")):
            continue
        for alias in node.names:
            sub = f"{dotted}.{alias.name}"
            target = sub if sub in known else module_of(dotted)
            if target:
                targets.add(target)
    runs = set()
    for target in targets:
        runs.add(target)
        # The packages above the target run first, unless the importer is inside them.
        runs.update(a for a in _ancestors(target) if a != name and a not in _ancestors(name))
    runs.discard(name)
    return runs


def import_graph(root: Path = SRC) -> dict[str, set[str]]:
    known = modules(root)
    return {name: imports_of(name, path, known) for name, path in known.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One shortest cycle through each strongly connected component that has one (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    found = []
    for component in components:
        start = min(component)
        paths, seen, frontier = {start: [start]}, {start}, [start]
        cycle = None
        while frontier and cycle is None:  # breadth first: a shortest way back to start
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & component):
                    if w == start:
                        cycle = [*paths[v], start]
                        break
                    if w not in seen:
                        seen.add(w)
                        paths[w] = [*paths[v], w]
                        nxt.append(w)
                if cycle:
                    break
            frontier = nxt
        found.append(cycle or sorted(component))
    return sorted(found)


def test_the_package_has_no_import_cycle():
    found = cycles(import_graph())
    assert not found, "import cycles:\n" + "\n".join(" -> ".join(c) for c in found)


def test_the_graph_reads_every_kind_of_import(tmp_path):
    """The reader finds a cycle hidden in each way an import can be written."""
    pkg = tmp_path / "armrl"
    (pkg / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "",
        "a.py": "def f():\n    from armrl.sub import b\n",  # inside a function, a submodule
        "sub/__init__.py": "",
        "sub/b.py": "from . import c\n",  # relative
        "sub/c.py": "import armrl.d\n",
        "d.py": "from armrl.sub.b import name\nREF = 'armrl.e:run'\n",  # a name; a reference
        "e.py": "from .a import f\n",
        "f.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import armrl.a\n",
        "g.py": "from armrl import sub\n",  # runs sub/__init__, which imports g
        "sub/h.py": "",
    }
    for name, text in files.items():
        (pkg / name).write_text(text)
    graph = import_graph(tmp_path)
    assert graph["armrl.a"] == {"armrl.sub", "armrl.sub.b"}
    assert graph["armrl.sub.b"] == {"armrl.sub.c"}
    assert graph["armrl.d"] == {"armrl.sub", "armrl.sub.b", "armrl.e"}
    assert graph["armrl.f"] == set()
    assert cycles(graph) == [
        ["armrl.a", "armrl.sub.b", "armrl.sub.c", "armrl.d", "armrl.e", "armrl.a"]
    ]
    (pkg / "sub/__init__.py").write_text("def f():\n    from armrl import g\n")
    assert ["armrl.g", "armrl.sub", "armrl.g"] in cycles(import_graph(tmp_path))
