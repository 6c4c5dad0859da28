"""Module layout of the collision layer: no import cycle through it, no oversized file.

The import graph of ``cdpr_model`` is read from the sources (every ``import`` of a package
module, at module level or inside a function; ``if TYPE_CHECKING:`` blocks excluded), and
its strongly connected components are computed: none with more than one module may contain
a module of the collision layer (scene, scenario, collision.*, geometry, rotations, poses).
"""
from __future__ import annotations

import ast
from pathlib import Path

import cdpr_model

PKG = Path(cdpr_model.__file__).resolve().parent
LAYER = ("scene", "scenario", "collision", "geometry", "rotations", "poses", "meshes", "scene_ops", "path_validity",
         "kinematics")
MAX_LINES = 600


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join(parts) or "__init__"


def imports(path: Path, name: str, known: set[str]) -> set[str]:
    tree = ast.parse(path.read_text())
    pkg = name.split(".")[:-1] if path.name != "__init__.py" else name.split(".") if name != "__init__" else []
    out: set[str] = set()

    def visit(node, skip=False):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[:len(pkg) - (node.level - 1)] if node.level > 1 else pkg
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.startswith("cdpr_model"):
                target = node.module[len("cdpr_model"):].lstrip(".")
            else:
                target = None
            if target is not None:
                for alias in node.names:                      # "from . import geometry" names a module
                    sub = f"{target}.{alias.name}" if target else alias.name
                    if sub in known:
                        out.add(sub)
                if target in known:
                    out.add(target)
        for child in ast.iter_child_nodes(node):
            visit(child)
    visit(tree)
    out.discard(name)
    return out


def graph() -> dict[str, set[str]]:
    files = {module_name(p): p for p in PKG.rglob("*.py")}
    known = set(files)
    return {n: imports(p, n, known) for n, p in files.items()}


def cycles(g: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(comp)
    for v in g:
        if v not in index:
            strong(v)
    return out


def in_layer(name: str) -> bool:
    return name.split(".")[0] in LAYER


def test_graph_reader_sees_known_edges():
    g = graph()
    assert {"collision.state", "collision.jit_motion", "collision.distance", "scenario", "robot"} <= g["scene"]
    assert "rotations" in g["collision.motion"] and "collision.model" in g["collision.state"]
    assert "collision.jit" in g["collision.jit_motion"]
    assert "scenario" in g["collision.model"] and "geometry" in g["collision.state"]
    # the reader does find a cycle when there is one
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]


def test_no_import_cycle_through_the_collision_layer():
    bad = [c for c in cycles(graph()) if any(in_layer(n) for n in c)]
    assert not bad, bad


def test_collision_layer_files_are_small():
    sizes = {module_name(p): len(p.read_text().splitlines()) for p in PKG.rglob("*.py")}
    big = {n: s for n, s in sizes.items() if in_layer(n) and s > MAX_LINES}
    assert not big, big
    assert (PKG / "collision" / "state.py").exists() and (PKG / "scenario.py").exists()
