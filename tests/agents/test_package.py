"""The shape of the `agents` package, read from its source with `ast`: an acyclic import graph, the layers, small parts.

- The imports between ``agents`` modules form no cycle, at module level and
  with the imports inside functions.
- ``agents.common`` imports nothing of ``agents`` outside itself; an algorithm
  (``ppo``, ``reinforce``, ``dvrl``, ``imitation``) imports only ``agents.common``; the
  evaluation harness imports no trainer, not even inside a function.

The size limits of every package are checked by ``tests/test_sizes.py``.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "agents"
ALGORITHMS = ("agents.ppo", "agents.reinforce", "agents.dvrl", "agents.imitation")
TRAINERS = (*ALGORITHMS, "agents.trainers")


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules(root: Path = ROOT, package: str = "agents") -> dict[str, Path]:
    return {module_name(p, root): p for p in sorted((root / package).rglob("*.py"))}


def _targets(node: ast.Import | ast.ImportFrom, here: str, is_package: bool, known: set[str]) -> set[str]:
    """The modules of ``known`` an import statement of module ``here`` names (``from X import y``: X.y, else X)."""
    if isinstance(node, ast.Import):
        return {a.name for a in node.names if a.name in known}
    base = node.module or ""
    if node.level:  # relative to the package of ``here`` (``here`` itself for an __init__)
        parts = here.split(".") if is_package else here.split(".")[:-1]
        parts = parts[: len(parts) - node.level + 1]
        base = ".".join(parts + ([base] if base else []))
    found = set()
    for alias in node.names:
        if f"{base}.{alias.name}" in known:
            found.add(f"{base}.{alias.name}")
        elif base in known:
            found.add(base)
    return found


def imports(path: Path, here: str, known: set[str], module_level: bool) -> set[str]:
    """The modules of ``known`` that ``path`` imports: at module level only (class bodies included), or anywhere."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if module_level and isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                continue
            if isinstance(child, ast.Import | ast.ImportFrom):
                found.update(_targets(child, here, path.name == "__init__.py", known))
            visit(child)

    visit(ast.parse(path.read_text(), filename=str(path)))
    return found - {here}


def import_graph(mods: dict[str, Path], module_level: bool = True) -> dict[str, set[str]]:
    return {name: imports(path, name, set(mods), module_level) for name, path in mods.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` as a path that ends where it starts, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def walk(node: str, path: list[str]) -> list[str] | None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [node, nxt] if nxt in path else [node, nxt]
            if nxt not in state and (cycle := walk(nxt, [*path, node])):
                return cycle
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := walk(start, [])):
            return cycle
    return None


def test_the_module_level_import_graph_of_agents_is_acyclic():
    graph = import_graph(modules())
    assert graph["agents.trainers"] >= {
        "agents.ppo",
        "agents.reinforce",
        "agents.dvrl",
        "agents.imitation",
    }  # the graph is read
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_with_the_imports_inside_functions_no_cycle_either():
    graph = import_graph(modules(), module_level=False)
    assert graph["agents.commands"] >= {
        "agents.trainers",
        "agents.evaluation.compare",
    }  # function-level, read
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_the_cycle_finder_finds_a_cycle_through_a_from_import(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg import b\n")
    (pkg / "b.py").write_text("def f():\n    from pkg import a\n")
    (pkg / "c.py").write_text("from pkg.b import f\nfrom . import a\n")
    graph = import_graph(modules(tmp_path, "pkg"))
    assert graph == {"pkg": set(), "pkg.a": {"pkg.b"}, "pkg.b": set(), "pkg.c": {"pkg.a", "pkg.b"}}
    assert find_cycle(graph) is None
    (pkg / "b.py").write_text("import pkg.c\n")
    assert find_cycle(import_graph(modules(tmp_path, "pkg"))) == ["pkg.a", "pkg.b", "pkg.c", "pkg.a"]


def test_common_algorithms_and_the_evaluation_harness_import_only_what_their_layer_allows():
    mods = modules()
    anywhere = import_graph(mods, module_level=False)
    bad = {m: sorted(d for d in deps if not d.startswith("agents.common")) for m, deps in anywhere.items()
           if m.startswith("agents.common") or m in ALGORITHMS}  # fmt: skip
    assert not {m: d for m, d in bad.items() if d}, bad
    harness = {
        m: sorted(deps & set(TRAINERS)) for m, deps in anywhere.items() if m.startswith("agents.evaluation")
    }
    assert not {m: d for m, d in harness.items() if d}, harness
