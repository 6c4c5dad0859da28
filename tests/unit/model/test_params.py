"""cdpr_model.params, the one parameter-spec type of every node (issue 26 items 1 and 3): each
kind's validator against hand-picked values at and beyond the bounds, the descriptor fields
rclpy checks, the table text, and the property that a value inside the stated range is accepted
and one outside refused (independent oracle: the bounds compared by hand)."""
from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cdpr_model.params import (descriptor_fields, markdown_table, problem, range_text, replace_table, spec,
                               table_in)

F = spec("f", float, "a float", 0.5, 2.0)
F_OPEN = spec("fo", float, "open below", 0.0, 1.0, low_open=True)
F_ZERO = spec("fz", float, "zero or range", 0.05, 10.0, zero_ok=True)
F_INF = spec("fi", float, "up to inf", 0.0, math.inf, inf_ok=True)
I = spec("i", int, "an int", 1, 50)
S = spec("s", str, "a choice", choices=("yaw", "full"))
S_NE = spec("sn", str, "non-empty", non_empty=True)
B = spec("b", bool, "a bool")
L = spec("l", list, "strings", max_len=3)


@pytest.mark.parametrize("s, value, says", [
    (F, 0.5, ""), (F, 2.0, ""), (F, 1, ""), (F, 0.4999, "out of range [0.5, 2]"), (F, 2.0001, "out of range"),
    (F, math.nan, "NaN"), (F, math.inf, "finite"), (F, -math.inf, "finite"), (F, 1e308, "out of range"),
    (F, "1.0", "must be a number"), (F, True, "must be a number"), (F, None, "must be a number"),
    (F_OPEN, 0.0, "out of range (0, 1]"), (F_OPEN, 1e-300, ""), (F_OPEN, 1.0, ""),
    (F_ZERO, 0.0, ""), (F_ZERO, 0.01, "out of range [0.05, 10] or 0"), (F_ZERO, -0.0, ""), (F_ZERO, 10.0, ""),
    (F_INF, math.inf, ""), (F_INF, -math.inf, "finite"), (F_INF, math.nan, "NaN"), (F_INF, -1.0, "out of range"),
    (I, 1, ""), (I, 50, ""), (I, 51, "out of range [1, 50]"), (I, 1_000_000_000, "out of range"), (I, 0, "out of range"),
    (I, 3.0, "must be an integer"), (I, False, "must be an integer"),
    (S, "yaw", ""), (S, "Yaw", "must be one of yaw | full"), (S, "", "must be one of"), (S, 3, "must be a string"),
    (S_NE, "x", ""), (S_NE, "", "must not be empty"), (S_NE, "  ", "must not be empty"),
    (B, True, ""), (B, 1, "must be a bool"), (B, "true", "must be a bool"),
    (L, ["a", ""], ""), (L, [], ""), (L, ["a"] * 4, "at most 3"), (L, "abc", "list of strings"), (L, [1], "list of strings"),
])
def test_problem_says_why(s, value, says):
    why = problem(s, value)
    assert (why == "") == (says == ""), (value, why)
    assert says in why and (not why or f"'{s.name}'" in why), why


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_a_float_is_accepted_exactly_inside_its_stated_range(v):
    inside = (not math.isnan(v)) and 0.5 <= v <= 2.0
    assert (problem(F, v) == "") == inside
    inside_zero = (not math.isnan(v)) and (v == 0.0 or 0.05 <= v <= 10.0)
    assert (problem(F_ZERO, v) == "") == inside_zero
    inside_open = (not math.isnan(v)) and 0.0 < v <= 1.0
    assert (problem(F_OPEN, v) == "") == inside_open


@given(st.integers(min_value=-(2 ** 70), max_value=2 ** 70))
def test_an_int_is_accepted_exactly_inside_its_stated_range(v):
    assert (problem(I, v) == "") == (1 <= v <= 50)


def test_descriptor_fields_carry_what_rclpy_can_check():
    d = descriptor_fields(F)
    assert d["float_range"] == (0.5, 2.0) and d["read_only"] is False and "[0.5, 2]" in d["description"]
    assert descriptor_fields(F_ZERO)["float_range"] == (0.0, 10.0)      # the hull; "or 0" is the validator's
    assert "float_range" not in descriptor_fields(F_INF)                # rclpy cannot say .inf
    assert descriptor_fields(I)["int_range"] == (1, 50)
    ro = descriptor_fields(spec("r", str, "read at start", live=False))
    assert ro["read_only"] is True and "read-only" in ro["description"]
    assert "yaw | full" in descriptor_fields(S)["description"]


def test_markdown_table_rows_and_the_markers():
    table = markdown_table([F, S, L, B], {"f": 1.0, "s": "yaw", "l": ["/a"], "b": False})
    rows = table.splitlines()
    assert rows[2] == "| `f` | float | 1 | [0.5, 2] | live | a float |"
    assert rows[3] == '| `s` | str | "yaw" | yaw \\| full | live | a choice |'
    assert rows[4] == '| `l` | string[] | ["/a"] | strings (at most 3) | live | strings |'
    assert rows[5] == "| `b` | bool | false | true / false | live | a bool |"
    page = "intro\n<!-- x:begin -->\nold\n<!-- x:end -->\nrest\n"
    new = replace_table(page, table, "x")
    assert table_in(new, "x") == table and new.startswith("intro\n") and new.endswith("rest\n")
    with pytest.raises(ValueError):
        table_in(page, "y")
    assert range_text(F_INF) == "[0, .inf]"
