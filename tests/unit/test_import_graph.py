"""No import cycle between the modules of src/ (issue #21).

An AST scan of every module of the Python packages under src/ builds the module graph: an edge
A → B for every ``import``/``from … import`` in A that names B — at module level, inside
functions (deferred imports) and under ``if TYPE_CHECKING:`` alike, because a deferred or
type-only import that closes a loop still means the two modules call into each other (the
margins → robot call cycle of issue #21 was held together by a TYPE_CHECKING import and
callbacks into the robot's private methods). ``from pkg import name`` is an edge to the module
``pkg.name`` when that is a module, else to ``pkg`` (its ``__init__``). Importing a submodule is
not counted as an edge to its parent packages (Python runs their ``__init__`` first, but that
is the package's own business, not a dependency of the importer).

The test fails with every cycle it finds, as the import statements (file:line) that form it.
``KNOWN_CYCLES`` lists the cycles of files that other branches own this round, so that the test
guards everything else now; each entry must still be a cycle (remove it when it is fixed).
"""
from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"

#: Strongly connected components (sets of modules) known on main and owned by other branches;
#: the lead removes an entry when its branch lands. Empty sets are not allowed.
KNOWN_CYCLES: list[frozenset[str]] = [
]


def _modules(src: Path = SRC) -> dict[str, Path]:
    """Module name → file for every package directory ``src/<dist>/<pkg>/`` with an __init__."""
    out: dict[str, Path] = {}
    for init in sorted(src.glob("*/*/__init__.py")):
        root = init.parent.parent
        for path in sorted(init.parent.rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _package_of(module: str, path: Path) -> str:
    return module if path.name == "__init__.py" else module.rpartition(".")[0]


def _imports(module: str, path: Path, known: dict[str, Path]) -> list[tuple[str, int]]:
    """(target module, line) of every internal import in ``module``, wherever it sits."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out: list[tuple[str, int]] = []

    def resolve(name: str) -> str | None:
        while name and name not in known:
            name = name.rpartition(".")[0]
        return name or None

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = resolve(alias.name)
                if target:
                    out.append((target, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _package_of(module, path)
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                stem = f"{base}.{node.module}" if node.module else base
            else:
                stem = node.module or ""
            for alias in node.names:
                full = f"{stem}.{alias.name}"
                target = full if full in known else resolve(stem)
                if target:
                    out.append((target, node.lineno))
    return [(t, line) for t, line in out if t != module]


def _graph(src: Path = SRC) -> tuple[dict[str, dict[str, int]], dict[str, Path]]:
    known = _modules(src)
    graph: dict[str, dict[str, int]] = {m: {} for m in known}
    for module, path in known.items():
        for target, line in _imports(module, path, known):
            graph[module].setdefault(target, line)
    return graph, known


@functools.lru_cache(maxsize=1)
def _src_graph() -> tuple[dict[str, dict[str, int]], dict[str, Path]]:
    """The graph of this tree's src/ (parsed once per session)."""
    return _graph(SRC)


def _components(graph: dict[str, dict[str, int]]) -> list[frozenset[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[frozenset[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = set()
                while True:
                    top = stack.pop()
                    on_stack.discard(top)
                    comp.add(top)
                    if top == node:
                        break
                if len(comp) > 1:
                    out.append(frozenset(comp))
    return out


def _one_cycle(graph: dict[str, dict[str, int]], comp: frozenset[str]) -> list[str]:
    """A shortest cycle through the alphabetically first module of ``comp`` (BFS)."""
    start = min(comp)
    prev: dict[str, str] = {}
    queue = [start]
    while queue:
        node = queue.pop(0)
        for child in sorted(graph[node]):
            if child not in comp:
                continue
            if child == start:
                path = [node]
                while path[-1] != start:
                    path.append(prev[path[-1]])
                return [start] + path[::-1][1:] + [start] if len(path) > 1 else [start, node, start]
            if child not in prev:
                prev[child] = node
                queue.append(child)
    return [start]


def _describe(graph: dict[str, dict[str, int]], known: dict[str, Path], comp: frozenset[str],
              src: Path = SRC) -> str:
    cycle = _one_cycle(graph, comp)
    steps = [f"    {a} -> {b}  ({known[a].relative_to(src.parent)}:{graph[a][b]})" for a, b in zip(cycle, cycle[1:])]
    return f"  cycle among {sorted(comp)}:\n" + "\n".join(steps)


def test_the_scan_sees_the_known_edges() -> None:
    """The scanner is not blind: module-level, deferred (function-level) and TYPE_CHECKING
    imports of this tree are edges, relative ones resolved."""
    graph, known = _src_graph()
    assert len(known) > 60
    assert "cdpr_model.wrench_model" in graph["cdpr_model.robot"]                  # module level, relative
    assert "cdpr_model.margins" in graph["cdpr_model.robot"]                       # `from . import margins`
    assert "cdpr_model.robot" in graph["cdpr_model.io.caspr"]                      # TYPE_CHECKING + deferred
    assert "cdpr_model.io.caspr" in graph["cdpr_model.robot_files"]                # deferred, in a function
    assert "cdpr_model.margins.jit" in graph["cdpr_model.margins"]                 # `from . import jit`
    assert "cdpr_model" in graph["cdpr_controller_sim.faults"]                     # absolute, a package


def test_a_deferred_and_type_only_cycle_is_found(tmp_path: Path) -> None:
    """The shape of the former margins ↔ robot cycle: robot imports margins at module level,
    margins imports robot only for typing and its kernel imports the package in a function."""
    pkg = tmp_path / "dist" / "pkg"
    (pkg / "margins").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .robot import Robot\n")
    (pkg / "robot.py").write_text("from . import margins as _m\nclass Robot: ...\n")
    (pkg / "margins" / "__init__.py").write_text(
        "from typing import TYPE_CHECKING\nfrom . import jit\nif TYPE_CHECKING:\n    from ..robot import Robot\n")
    (pkg / "margins" / "jit.py").write_text("def warm_up():\n    from . import margins\n    return margins\n")
    (pkg / "leaf.py").write_text("import pkg.robot\n")
    graph, known = _graph(tmp_path)
    assert graph["pkg.margins.jit"] == {"pkg.margins": 2}
    assert graph["pkg.leaf"] == {"pkg.robot": 1}
    comps = _components(graph)
    assert comps == [frozenset({"pkg.robot", "pkg.margins", "pkg.margins.jit"})]
    text = _describe(graph, known, comps[0], tmp_path)
    assert "pkg.margins -> pkg.margins.jit  (" in text and "dist/pkg/margins/__init__.py:2)" in text


def test_the_cycle_finder_finds_cycles() -> None:
    graph = {"a": {"b": 1}, "b": {"c": 2}, "c": {"a": 3, "d": 4}, "d": {}, "e": {"f": 5}, "f": {"e": 6}}
    comps = sorted(_components(graph), key=min)
    assert comps == [frozenset("abc"), frozenset("ef")]
    assert _one_cycle(graph, comps[0]) == ["a", "b", "c", "a"]


def test_no_import_cycle_in_src() -> None:
    graph, known = _src_graph()
    comps = _components(graph)
    new = [c for c in comps if c not in KNOWN_CYCLES]
    stale = [c for c in KNOWN_CYCLES if c not in comps]
    message = ""
    if new:
        message += "import cycles between modules of src/:\n" + "\n".join(_describe(graph, known, c) for c in new)
    if stale:
        message += "\nKNOWN_CYCLES entries that are no longer cycles (remove them): " + str([sorted(c) for c in stale])
    assert not message, message


@pytest.mark.parametrize("module", ["cdpr_model.margins", "cdpr_model.margins.jit", "cdpr_model.margins.fast",
                                    "cdpr_model.margins.batched", "cdpr_model.margins.reference",
                                    "cdpr_model.wrench_model"])
def test_margins_never_reach_robot(module: str) -> None:
    """The margins compute from the WrenchModel alone: nothing they import leads to robot."""
    graph, _ = _src_graph()
    seen, todo = set(), [module]
    while todo:
        node = todo.pop()
        if node in seen:
            continue
        seen.add(node)
        todo.extend(graph[node])
    assert "cdpr_model.robot" not in seen


def _private_accesses(path: Path) -> list[tuple[int, str]]:
    """``x._name`` reads where x is not ``self``/``cls`` (dunders excepted)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            if not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")):
                out.append((node.lineno, ast.unparse(node)))
    return out


def test_no_private_attribute_crosses_the_margins_boundary() -> None:
    """robot.py, wrench_model.py and the margins package read no other object's private
    attributes (the three ``type: ignore``d reads of ``robot._pose_dependent_task`` and the calls
    of ``robot._wrench_matrix`` are gone). A module's own private helpers (``_jit.calls``…) are
    module attributes, not objects' — those reads are of modules imported by the file itself."""
    root = SRC / "cdpr_model" / "cdpr_model"
    files = [root / "robot.py", root / "wrench_model.py", *sorted((root / "margins").glob("*.py"))]
    own_modules = {"_jit", "_margins"}              # `from . import jit as _jit`: a module, not an object
    found = {str(f.relative_to(SRC)): [(line, text) for line, text in _private_accesses(f)
                                       if text.split(".")[0] not in own_modules]
             for f in files}
    assert not {k: v for k, v in found.items() if v}
