"""The package's imports run one way: no cycle among aogpu's modules, at module or function level.

Each module under ``aogpu/`` is parsed with ``ast`` (nothing is imported), every ``import`` and
``from ... import`` in it, at any depth, is resolved to the aogpu modules it loads, and the graph
must have no cycle. ``from PKG import name`` depends on ``PKG/__init__.py`` when ``name`` is not a
submodule (it reads a name that ``__init__`` must already have defined) and only on the submodule
otherwise. A package's ``__init__`` is not counted as a dependency of its own submodules: Python
always enters it first, and what breaks is a module reading names from one still half-run.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = "aogpu"
ROOT = Path(__file__).resolve().parents[1] / PACKAGE


def module_files(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, packages named by their ``__init__.py``."""
    modules = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def _resolve_from(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> dict[str, int]:
    """The aogpu modules ``module`` imports anywhere in its source -> line of the first import."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    found: dict[str, int] = {}
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_from(module, is_package, node)
            for alias in node.names:
                child = f"{base}.{alias.name}"
                targets.append(child if child in modules else base)
        for target in targets:
            if target in modules and target != module:
                found.setdefault(target, node.lineno)
    return found


def import_graph(root: Path = ROOT) -> dict[str, dict[str, int]]:
    modules = module_files(root)
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def find_cycle(graph: dict[str, dict[str, int]]) -> list[str]:
    """One cycle as [a, b, ..., a], or [] when there is none (iterative DFS, sorted order)."""
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    for start in sorted(graph):
        if state.get(start):
            continue
        stack = [(start, iter(sorted(graph[start])))]
        path = [start]
        state[start] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                stack.pop()
                path.pop()
                state[node] = 2
            elif state.get(child) == 1:
                return path[path.index(child):] + [child]
            elif not state.get(child):
                state[child] = 1
                path.append(child)
                stack.append((child, iter(sorted(graph.get(child, {})))))
    return []


def describe(cycle: list[str], graph: dict[str, dict[str, int]]) -> str:
    files = module_files()
    return " -> ".join(
        f"{a} ({files[a].relative_to(ROOT.parent)}:{graph[a][b]})" for a, b in zip(cycle, cycle[1:])
    ) + f" -> {cycle[-1]}"


def test_no_import_cycle_in_the_package():
    graph = import_graph()
    assert len(graph) > 30 and sum(map(len, graph.values())) > 100, "the walk found too few modules or imports"
    cycle = find_cycle(graph)
    assert not cycle, "import cycle: " + describe(cycle, graph)


def test_the_walk_sees_function_level_and_relative_imports(tmp_path):
    """The checker itself: a cycle closed only by a function-level relative import is found."""
    pkg = tmp_path / "aogpu"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .a import f\n")
    (pkg / "a.py").write_text("from .sub import b\n\ndef f():\n    return b.g()\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("def g():\n    from ..a import f\n    return f\n")
    graph = import_graph(pkg)
    assert graph["aogpu.a"] == {"aogpu.sub.b": 1}
    assert graph["aogpu.sub.b"] == {"aogpu.a": 2}
    assert graph["aogpu"] == {"aogpu.a": 1}
    assert find_cycle(graph) == ["aogpu.a", "aogpu.sub.b", "aogpu.a"]
    (pkg / "sub" / "b.py").write_text("def g():\n    return 1\n")
    assert find_cycle(import_graph(pkg)) == []


def test_volume_imports_without_the_file_formats():
    """``aogpu.volume`` sits below the file formats: it never imports ``aogpu.export``."""
    graph = import_graph()
    below = {"aogpu.volume"}
    todo = ["aogpu.volume"]
    while todo:
        for dep in graph[todo.pop()]:
            if dep not in below:
                below.add(dep)
                todo.append(dep)
    assert not [m for m in below if m.startswith("aogpu.export")], sorted(below)
    # And in a fresh interpreter, importing it first works (aogpu/__init__ runs on the way).
    code = "import aogpu.volume, aogpu; v = aogpu.AOVolume; print(v.__module__)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "aogpu.volume", r.stderr
