"""graph/'s imports: no module of the engine imports another that imports it back (lazy
imports inside functions count too), and the engine never imports a concrete node."""

import ast
from pathlib import Path

GRAPH = Path(__file__).resolve().parent.parent / "graph"


def graph_imports(folder: Path = GRAPH) -> dict[str, set[str]]:
    """Module name (``cli``, ``execute`` ...) -> the ``celtex.*`` modules it imports anywhere
    in its text, graph modules by their short name, others by their dotted name."""
    names = {p.stem for p in folder.glob("*.py")}
    imports: dict[str, set[str]] = {}
    for path in sorted(folder.glob("*.py")):
        found: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level == 1:  # from .x import y / from . import x
                    targets = [base] if base else [a.name for a in node.names]
                    found |= {t.split(".")[0] for t in targets}
                elif node.level == 0 and base.startswith("celtex."):
                    found.add(base[len("celtex.graph."):].split(".")[0] if base.startswith("celtex.graph.") else base)
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("celtex.graph."):
                        found.add(alias.name[len("celtex.graph."):].split(".")[0])
                    elif alias.name.startswith("celtex."):
                        found.add(alias.name)
        imports[path.stem] = {m for m in found if m in names or m.startswith("celtex.")} - {path.stem}
    return imports


def import_cycles(imports: dict[str, set[str]]) -> list[list[str]]:
    """Every cycle found by a depth-first walk (each as the modules along it, first repeated)."""
    cycles, state = [], {}

    def visit(module: str, trail: list[str]) -> None:
        if state.get(module) == "done" or module not in imports:
            return
        if state.get(module) == "open":
            cycles.append(trail[trail.index(module):] + [module])
            return
        state[module] = "open"
        for target in sorted(imports[module]):
            visit(target, trail + [module])
        state[module] = "done"

    for module in sorted(imports):
        visit(module, [])
    return cycles


def test_the_walk_finds_a_cycle_through_a_lazy_import(tmp_path):
    (tmp_path / "a.py").write_text("from .b import x\n")
    (tmp_path / "b.py").write_text("def f():\n    from .a import y\n")
    (tmp_path / "c.py").write_text("from . import a\n")
    assert import_cycles(graph_imports(tmp_path)) == [["a", "b", "a"]]


def test_no_import_cycle_in_graph():
    imports = graph_imports()
    assert {"execute", "farm", "evaluate"} <= set(imports)  # the walk sees the engine
    assert "farm" in imports["execute"] and "evaluate" in imports["farm"]
    assert import_cycles(imports) == []


def test_graph_never_imports_a_concrete_node():
    offenders = {m: sorted(t for t in targets if t.startswith("celtex.nodes")) for m, targets in graph_imports().items()}
    assert {m: t for m, t in offenders.items() if t} == {}
