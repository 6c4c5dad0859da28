"""launch/cdpr.launch.py is for real Jazzy installs (no `launch` package on PyPI), so it cannot
run here; these checks make sure it names executables and parameter files that really exist."""
from __future__ import annotations

import ast
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
LAUNCH = REPO / "src/cdpr_bringup/launch/cdpr.launch.py"


def _nodes() -> list[dict[str, str]]:
    tree = ast.parse(LAUNCH.read_text())
    out = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            kw = {k.arg: k.value for k in call.keywords}
            params = [c.value for c in ast.walk(kw["parameters"]) if isinstance(c, ast.Constant)
                      and isinstance(c.value, str) and c.value.endswith(".yaml")]
            out.append({"package": kw["package"].value, "executable": kw["executable"].value,
                        "params": params})
    return out


def test_launch_file_starts_every_node_with_a_parameter_file_that_exists():
    compile(LAUNCH.read_text(), str(LAUNCH), "exec")
    nodes = _nodes()
    assert {n["executable"] for n in nodes} == {"model_node", "planner_node", "controller_node", "recorder_node",
                                                   "viz_node"}
    for node in nodes:
        setup = (REPO / "src" / node["package"] / "setup.py").read_text()
        assert re.search(rf'"{node["executable"]}\s*=\s*{node["package"]}\.', setup), node
        assert len(node["params"]) == 1 and (REPO / "config" / node["params"][0]).is_file(), node
        # a ROS parameter file applies only to the node named at its top level
        assert re.search(rf"^{node['executable']}:", (REPO / "config" / node["params"][0]).read_text(), re.M), node


def test_launch_file_is_installed_into_the_share_directory():
    setup = (REPO / "src/cdpr_bringup/setup.py").read_text()
    assert '"launch/cdpr.launch.py"' in setup and '"/launch"' in setup


def test_every_node_is_required_a_node_exit_shuts_the_launch_down():
    """Issue 10 item 5: on main a node that died left the others running and launch exited 0.
    Each Node must have an OnProcessExit handler that emits Shutdown."""
    text = LAUNCH.read_text()
    tree = ast.parse(text)
    calls = {getattr(c.func, "id", getattr(c.func, "attr", None)) for c in ast.walk(tree) if isinstance(c, ast.Call)}
    assert {"RegisterEventHandler", "OnProcessExit", "EmitEvent", "Shutdown"} <= calls
    handler = next(f for f in tree.body if isinstance(f, ast.FunctionDef) and f.name == "_required")
    src = ast.get_source_segment(text, handler)
    assert "OnProcessExit(target_action=node" in src and "EmitEvent(event=Shutdown(" in src
    gen = next(f for f in tree.body if isinstance(f, ast.FunctionDef) and f.name == "generate_launch_description")
    body = ast.get_source_segment(text, gen)
    assert "*nodes," in body and "_required(n, name) for n, name in zip(nodes, NAMES)" in body
    names = next(n for n in tree.body if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "NAMES")
    assert [e.value for e in names.value.elts] == [n["executable"] for n in _nodes()]
