"""The package's shape: no import cycle between skinlod's modules, no import hidden in a function to
dodge one, and no module over the size that keeps one concern per file (issue 9)."""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "skinlod"
MAX_LINES = 500
# Optional third-party dependencies, imported where they are used so the package works without them.
OPTIONAL = ("matplotlib", "bpy", "ray")


def _module_name(path: Path, package: Path = PACKAGE) -> str:
    parts = path.relative_to(package.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _in_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(path: Path, package: Path = PACKAGE) -> tuple[set[str], list[tuple[int, str]]]:
    """(the package's modules imported at module level, (line, module) of imports inside functions)."""
    module = _module_name(path, package)
    tree = ast.parse(path.read_text())
    known = {_module_name(p, package) for p in package.rglob("*.py")}
    top: set[str] = set()
    nested: list[tuple[int, str]] = []

    def targets(node) -> list[str]:
        if isinstance(node, ast.Import):
            return [a.name for a in node.names]
        base = _resolve(module, path.name == "__init__.py", node)
        # "from skinlod import _core" names a module; "from skinlod.io import read_gltf" names a symbol.
        return [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]

    def visit(node, in_function: bool):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _in_type_checking(child):
                continue
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                for name in targets(child):
                    if in_function:
                        nested.append((child.lineno, name))
                    elif name in known:
                        top.add(name)
            visit(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    visit(tree, False)
    return top, nested


def _graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    graph = {}
    for path in package.rglob("*.py"):
        top, _ = _imports(path, package)
        name = _module_name(path, package)
        # Importing a submodule runs its package's __init__ first: edges to the parents too, except one's own.
        edges = set()
        for target in top:
            parts = target.split(".")
            edges |= {".".join(parts[:i]) for i in range(2, len(parts) + 1)}
        graph[name] = {e for e in edges if e != name and not name.startswith(e + ".")}
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of ``graph`` (module -> modules it imports), each as a path back to its start."""
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def walk(node: str, stack: list[str]):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt] if nxt in stack else [node, nxt])
            elif nxt not in state:
                walk(nxt, stack + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            walk(node, [node])
    return cycles


def test_the_import_graph_has_no_cycle():
    cycles = find_cycles(_graph())
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_cycle_check_sees_a_cycle(tmp_path):
    """The check above (the same _graph and find_cycles) on a package that has cycles: it reports them
    (guards against a check that can never fail)."""
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    sources = {"__init__.py": "", "a.py": "from pkg import b\n", "b.py": "from .sub import c\n",
               "sub/__init__.py": "", "sub/c.py": "import pkg.a\n",  # a -> b -> sub.c -> a
               "d.py": "from pkg import e\n", "e.py": "from . import d\n",  # d <-> e
               "f.py": "def late():\n    from pkg import a\n"}  # inside a function: not an edge
    for name, text in sources.items():
        (package / name).write_text(text)
    graph = _graph(package)
    assert graph["pkg.a"] == {"pkg.b"} and graph["pkg.b"] == {"pkg.sub", "pkg.sub.c"} and graph["pkg.f"] == set()
    cycles = find_cycles(graph)
    assert cycles == [["pkg.a", "pkg.b", "pkg.sub.c", "pkg.a"], ["pkg.d", "pkg.e", "pkg.d"]], cycles
    assert find_cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_no_package_import_inside_a_function():
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        _, nested = _imports(path)
        offenders += [f"{path.relative_to(PACKAGE)}:{line} imports {name}" for line, name in nested
                      if not name.startswith(OPTIONAL) and name != "importlib"]
    assert not offenders, "imports inside functions: " + ", ".join(offenders)


def test_no_module_over_the_size_limit():
    sizes = {str(p.relative_to(PACKAGE)): len(p.read_text().splitlines()) for p in PACKAGE.rglob("*.py")}
    assert not {k: v for k, v in sizes.items() if v > MAX_LINES}, sizes


def test_the_pipeline_keeps_its_public_names():
    import skinlod.pipeline as pipeline

    for name in pipeline.__all__:
        assert hasattr(pipeline, name), name
