"""The parameter tables of docs/planner.md, docs/controller.md and docs/interfaces.md are the
nodes' declarations (issue 26: one table per node, generated from the code by
scripts/param_tables.py and compared here)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
REPO = Path(__file__).resolve().parents[2]


def _script():
    spec = importlib.util.spec_from_file_location("param_tables", REPO / "scripts" / "param_tables.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


TABLES = _script().tables()


@pytest.mark.parametrize("page, tag, make", TABLES, ids=[t[1] for t in TABLES])
def test_the_docs_table_is_the_declarations(page, tag, make):
    from cdpr_model.params import table_in
    table = make()
    assert table_in(page.read_text(), tag) == table, f"run scripts/param_tables.py --write ({page.name} [{tag}])"
    assert table.count("\n") >= 3


def test_every_node_has_its_table():
    assert {t[1] for t in TABLES} == {"planner_node", "parameters", "model_node", "viz_node", "recorder_node"}
