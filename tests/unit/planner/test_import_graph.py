"""No import cycle inside cdpr_planner: the graph of every ``import`` statement of its modules
(module level, function level and ``if TYPE_CHECKING:`` alike, read from the source with ``ast``)
is acyclic, and the stages sit above the algorithms they wrap."""
from __future__ import annotations

import ast
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

PKG = Path(__file__).resolve().parents[3] / "src" / "cdpr_planner" / "cdpr_planner"


def _modules() -> dict[str, Path]:
    out = {}
    for path in PKG.rglob("*.py"):
        parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # ``from x import y``: y may be a submodule of x
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        else:
            continue
        found.update(t for t in targets if t in known and t != name)
    return found


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import cycle of ``graph`` (stdlib graphlib), or [] when it is acyclic."""
    try:
        tuple(TopologicalSorter(graph).static_order())
    except CycleError as exc:
        return list(exc.args[1])
    return []


def test_no_import_cycle_inside_cdpr_planner():
    mods = _modules()
    graph = {m: _imports(m, p, set(mods)) for m, p in mods.items()}
    assert len(graph) > 25 and "cdpr_planner.stages.pipeline" in graph
    assert graph["cdpr_planner.stages.search"] >= {"cdpr_planner.search", "cdpr_planner.bidirectional"}
    assert _cycle(graph) == []
    # layering: the algorithm modules never reach up to the stages or the facade
    for m, deps in graph.items():
        if m.startswith("cdpr_planner.stages") or m in ("cdpr_planner", "cdpr_planner.rrt_star",
                                                        "cdpr_planner.planner_node", "cdpr_planner.warmup"):
            continue
        assert not any(d.startswith("cdpr_planner.stages") or d == "cdpr_planner.rrt_star" for d in deps), (m, deps)


def test_the_cycle_finder_finds_cycles():
    assert sorted(set(_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}))) == ["a", "b", "c"]
    assert _cycle({"a": {"b"}, "b": set()}) == []
