"""The parameter-range oracle shared by the unit and the integration parameter tests: is a value
inside the range a :class:`cdpr_model.params` spec states, compared by hand (independently of
``cdpr_model.params.problem``, the code under test)."""
from __future__ import annotations

import math
from typing import Any


def inside_stated_range(s: Any, v: Any) -> bool:
    """Is ``v`` inside the stated range of spec ``s`` (kind, choices, low/high, open low end,
    zero allowed, +inf allowed, list length, non-empty strings)?"""
    if s.kind is bool:
        return type(v) is bool
    if s.kind is str:
        return isinstance(v, str) and (v in s.choices if s.choices else bool(v.strip()) or not s.non_empty)
    if s.kind is list:
        return isinstance(v, list) and all(isinstance(x, str) for x in v) and len(v) <= (s.max_len or 10 ** 9)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (s.kind is int and not isinstance(v, int)):
        return False
    if v != v:
        return False
    if s.zero_ok and v == 0:
        return True
    if math.isinf(v):
        return s.inf_ok and v > 0
    return (s.low < v if s.low_open else s.low <= v) and v <= s.high
