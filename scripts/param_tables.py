#!/usr/bin/env python3
"""The parameter tables of the docs, generated from the nodes' declarations (issue 26).

    scripts/in_env.sh python scripts/param_tables.py          # check: exit 1 when a table differs
    scripts/in_env.sh python scripts/param_tables.py --write  # rewrite the tables in place

Tables (between ``<!-- <node>:begin -->`` and ``<!-- <node>:end -->``): planner_node in
docs/planner.md, controller_node in docs/controller.md (``parameters``, defaults of
config/controller.yaml), model_node, viz_node and recorder_node in docs/interfaces.md.
"""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]


def tables() -> list[tuple[Path, str, Callable[[], str]]]:
    """(page, marker tag, table generator) of every node."""
    from cdpr_bringup import recorder_node, viz_node
    from cdpr_controller_sim import controller_node, parameters
    from cdpr_model import model_node
    from cdpr_planner import planner_node

    docs = REPO / "docs"
    return [
        (docs / "planner.md", "planner_node", planner_node.markdown_table),
        (docs / "controller.md", "parameters", lambda: parameters.markdown_table(controller_node._file_defaults())),
        (docs / "interfaces.md", "model_node", model_node.markdown_table),
        (docs / "interfaces.md", "viz_node", viz_node.markdown_table),
        (docs / "interfaces.md", "recorder_node", recorder_node.markdown_table),
    ]


def main(argv: list[str]) -> int:
    from cdpr_model.params import replace_table, table_in

    write = "--write" in argv
    stale = []
    for page, tag, make in tables():
        text = page.read_text()
        table = make()
        if table_in(text, tag) != table:
            stale.append(f"{page.relative_to(REPO)} [{tag}]")
            if write:
                page.write_text(replace_table(text, table, tag))
    for s in stale:
        print(("rewritten: " if write else "differs from the code: ") + s)
    return 1 if stale and not write else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
