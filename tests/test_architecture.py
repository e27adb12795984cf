"""Module boundaries of the package, read from the source with ``ast`` (nothing is imported).

Every ``import`` counts, at module level or inside a function (a lazy import is still
a dependency, and a cycle through one is still a cycle); only imports under
``if TYPE_CHECKING:`` are left out, as they never run. An import of ``a.b`` is an
edge to module ``a.b`` (``from a import b`` to ``a.b`` when that is a module, else
to ``a``); the parent packages' ``__init__`` are not counted as edges.

The rules:

- the MCP face and the ROS face do not import each other;
- the skills, the perception core, the plugins and the faces (mcp, ros, tree) do not
  import the tooling (``vlaskills.bench``, ``vlaskills.eval``) nor the test support
  (``vlaskills.testing``): they import them;
- the plugins do not import the faces (mcp, ros, tree, cli, commands);
- no import cycles among vlaskills' modules.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "vlaskills"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _import_nodes(tree: ast.AST) -> Iterator[ast.Import | ast.ImportFrom]:
    """Every import statement in ``tree``, nested ones included, except TYPE_CHECKING's."""
    for node in ast.iter_child_nodes(tree):  # in source order
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                yield from _import_nodes(ast.Module(body=[child], type_ignores=[]))
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        yield from _import_nodes(node)


def _resolve(module: str, is_package: bool, node: ast.Import | ast.ImportFrom) -> set[str]:
    """The vlaskills modules that ``node`` (in ``module``) imports."""
    targets: set[str] = set()
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        if node.level:
            base = module.split(".") if is_package else module.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            stem = ".".join([*base, *([node.module] if node.module else [])])
        else:
            stem = node.module or ""
        names = []
        for alias in node.names:
            child = f"{stem}.{alias.name}"
            names.append(child if child in MODULES else stem)
    for name in names:
        # `import a.b.c` names a.b.c; an attribute path resolves to its longest module
        while name and name not in MODULES:
            name = name.rpartition(".")[0]
        if name.startswith("vlaskills"):
            targets.add(name)
    return targets


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(), str(path))
        edges: set[str] = set()
        for node in _import_nodes(tree):
            edges |= _resolve(name, path.name == "__init__.py", node)
        edges.discard(name)
        graph[name] = edges
    return graph


GRAPH = _graph()


def _in(module: str, *areas: str) -> bool:
    return any(module == f"vlaskills.{a}" or module.startswith(f"vlaskills.{a}.") for a in areas)


def _violations(sources: tuple[str, ...], targets: tuple[str, ...]) -> list[str]:
    return sorted(
        f"{module} imports {target}"
        for module, edges in GRAPH.items()
        if _in(module, *sources)
        for target in edges
        if _in(target, *targets)
    )


def _cycles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(GRAPH.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    return sorted(found)


def _cycle_path(component: list[str]) -> str:
    """One concrete cycle inside ``component``, drawn a → b → ... → a."""
    members = set(component)
    start = component[0]
    # breadth-first from start's successors back to start, inside the component
    parents: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(GRAPH[v] & members):
                if w == start:
                    path = [start]
                    while v != start:
                        path.append(v)
                        v = parents[v]
                    return " → ".join([start, *reversed(path[1:]), start])
                if w not in parents:
                    parents[w] = v
                    nxt.append(w)
        frontier = nxt
    return " ⇄ ".join(component)  # pragma: no cover - a component always has a cycle


def test_the_walk_sees_the_package_and_lazy_imports():
    assert len(MODULES) > 50 and "vlaskills.bench.pipeline" in MODULES
    # a function-level import counts: the CLI's bench command imports the bench lazily
    assert "vlaskills.bench.cli" in GRAPH["vlaskills.commands"]
    assert "vlaskills.samples" in GRAPH["vlaskills.mcp.capabilities"]


def test_resolution_of_relative_and_submodule_imports():
    tree = ast.parse("from . import samples\nfrom ..perception import geometry\nfrom .x import y")
    nodes = list(_import_nodes(tree))
    assert _resolve("vlaskills.runtime", False, nodes[0]) == {"vlaskills.samples"}
    assert _resolve("vlaskills.bench.pipeline", False, nodes[1]) == {
        "vlaskills.perception.geometry"
    }
    assert _resolve("vlaskills.bench", True, nodes[2]) == {"vlaskills.bench"}
    guarded = ast.parse("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import a\n")
    assert [type(n).__name__ for n in _import_nodes(guarded)] == ["ImportFrom"]


def test_mcp_and_ros_faces_do_not_import_each_other():
    assert _violations(("mcp",), ("ros",)) == []
    assert _violations(("ros",), ("mcp",)) == []


def test_nothing_below_the_tooling_imports_bench_or_eval():
    lower = ("mcp", "ros", "tree", "skills", "perception", "perception_plugins")
    assert _violations(lower, ("bench", "eval")) == []
    assert _violations(lower, ("testing",)) == []  # test support is not runtime code


def test_plugins_do_not_import_the_faces():
    faces = ("mcp", "ros", "tree", "cli", "commands")
    assert _violations(("perception_plugins",), faces) == []


def test_no_import_cycles():
    cycles = [f"{_cycle_path(c)}  (all of: {', '.join(c)})" for c in _cycles()]
    assert cycles == [], "import cycles:\n" + "\n".join(cycles)
