"""The one error-code table (cdpr_planner.errors) against the interface files it mirrors, read
as text: PlanPath.srv's constants, ComputePath.action's (PlanPath's + CANCELED), and the names the
review prints are the same table."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from cdpr_planner.errors import ACTION_ONLY, PLAN_ERROR_NAMES, PlanErrorCode, error_name

REPO = Path(__file__).resolve().parents[3]
INTERFACES = REPO / "src" / "cdpr_interfaces"


def _constants(path: Path) -> dict[str, int]:
    return {m.group(1): int(m.group(2))
            for m in re.finditer(r"^\s*int32\s+([A-Z_][A-Z0-9_]*)\s*=\s*(-?\d+)", path.read_text(), re.M)}


def test_plan_path_srv_holds_the_table_without_the_action_codes():
    srv = _constants(INTERFACES / "srv" / "PlanPath.srv")
    assert srv == {c.name: int(c) for c in PlanErrorCode if c not in ACTION_ONLY}


def test_compute_path_action_holds_the_whole_table():
    action = _constants(INTERFACES / "action" / "ComputePath.action")
    assert action == {c.name: int(c) for c in PlanErrorCode}


def test_names_come_from_the_table():
    assert PLAN_ERROR_NAMES == {int(c): c.name for c in PlanErrorCode}
    assert error_name(13) == "TIMING_INFEASIBLE" and error_name(99) == "CODE_99"
    from cdpr_bringup import review
    assert review.PLAN_ERROR_NAMES is PLAN_ERROR_NAMES           # the review prints this table, no copy


def test_the_table_imports_nothing_heavy():
    """cdpr-review reads recorded codes where numpy's planner stack need not load."""
    code = ("import sys, cdpr_planner.errors; "
            "print(sorted(m for m in ('numpy', 'cdpr_model', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env={"PYTHONPATH": str(REPO / "src" / "cdpr_planner"), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
