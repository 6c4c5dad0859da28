"""Parameter specifications shared by every node (issue 26 items 1 and 3). ROS-free.

One :class:`ParamSpec` per parameter: its type, its inclusive range (or choice set), whether it
may be set while the node runs (``live``) and its description. The same spec

* validates a value (:func:`problem`: the reason it is refused, ``""`` when it is fine) — on a
  ``ros2 param set`` (the nodes' on-set callbacks), at start and for the planner's YAML files
  (:class:`cdpr_planner.config.PlannerConfig` keeps a spec per field);
* describes the ROS parameter (:func:`descriptor_fields`: ``FloatingPointRange`` /
  ``IntegerRange``, ``read_only``; :mod:`cdpr_model.node_params` builds the descriptor);
* writes the parameter table of the node's docs page (:func:`markdown_table`; a test compares
  the page with it).

NaN is always refused; ±inf only where ``inf_ok`` (+inf) says so; a value of the wrong type is
refused (an integer is accepted for a float parameter, a float never for an integer one).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: ``kind`` (bool, int, float, str or list for a string list), inclusive range
    ``[low, high]`` for numbers (``low_open``: low itself excluded; ``zero_ok``: 0 is also valid,
    e.g. "0 = off"; ``inf_ok``: +inf is valid), ``choices`` for strings, ``non_empty`` for strings,
    ``live`` = may be set while the node runs (else read-only: read at start)."""

    name: str
    kind: type
    description: str
    low: float | None = None
    high: float | None = None
    live: bool = True
    zero_ok: bool = False
    inf_ok: bool = False
    non_empty: bool = False
    choices: tuple[str, ...] | None = None
    low_open: bool = False
    max_len: int | None = None

    def problem(self, value: Any) -> str:
        """Why ``value`` is not valid ("" when it is); :func:`problem`."""
        return problem(self, value)


def spec(name: str, kind: type, description: str, low: float | None = None, high: float | None = None, *,
         live: bool = True, zero_ok: bool = False, inf_ok: bool = False, non_empty: bool = False,
         choices: Sequence[str] | None = None, low_open: bool = False, max_len: int | None = None) -> ParamSpec:
    """A :class:`ParamSpec` (positional name, kind, description, low, high; the rest by keyword)."""
    return ParamSpec(name, kind, description, low, high, live, zero_ok, inf_ok, non_empty,
                     tuple(choices) if choices is not None else None, low_open, max_len)


def fmt(v: float) -> str:
    """A bound as the tables show it (``.inf`` like YAML)."""
    if math.isinf(v):
        return ".inf" if v > 0 else "-.inf"
    return f"{v:g}"


def _bound(s: ParamSpec, v: float) -> str:
    """A bound of ``s``: exact for an integer parameter (1000000, not 1e+06)."""
    return str(int(v)) if s.kind is int and math.isfinite(v) else fmt(v)


def range_text(s: ParamSpec) -> str:
    """The valid values of ``s`` as one short text ("(0, 10]", "0 or [0.05, 10]", "yaw | full")."""
    if s.kind in (int, float):
        lo = s.low if s.low is not None else -math.inf
        hi = s.high if s.high is not None else math.inf
        text = f"{'(' if s.low_open else '['}{_bound(s, lo)}, {_bound(s, hi)}]"
        return "0 or " + text if s.zero_ok else text
    if s.kind is str:
        if s.choices is not None:
            return " | ".join(s.choices)
        return "non-empty" if s.non_empty else "any"
    if s.kind is list:
        return f"strings (at most {s.max_len})" if s.max_len else "strings"
    return "true / false"


def _what(s: ParamSpec) -> str:
    return {bool: "a bool", int: "an integer", float: "a number", str: "a string", list: "a list of strings"}[s.kind]


def problem(s: ParamSpec, value: Any) -> str:
    """Why ``value`` is not valid for ``s`` ("" when it is). The reason names the parameter."""
    name = s.name
    if s.kind is bool:
        return "" if isinstance(value, bool) else f"'{name}' must be {_what(s)}, got {value!r}"
    if s.kind is str:
        if not isinstance(value, str):
            return f"'{name}' must be {_what(s)}, got {value!r}"
        if s.non_empty and not value.strip():
            return f"'{name}' must not be empty"
        if s.choices is not None and value not in s.choices:
            return f"'{name}' must be one of {' | '.join(s.choices)}, got {value!r}"
        return ""
    if s.kind is list:
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)) or \
                not all(isinstance(v, str) for v in value):
            return f"'{name}' must be {_what(s)}, got {value!r}"
        if s.max_len is not None and len(value) > s.max_len:
            return f"'{name}' has {len(value)} entries, at most {s.max_len}"
        return ""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"'{name}' must be {_what(s)}, got {value!r}"
    if s.kind is int and not isinstance(value, int):
        return f"'{name}' must be an integer, got {value!r}"
    v = float(value)
    if math.isnan(v):
        return f"'{name}' must be a number, got NaN"
    if s.zero_ok and v == 0.0:
        return ""
    if math.isinf(v) and not (s.inf_ok and v > 0):
        return f"'{name}' must be finite, got {value!r}"
    lo = s.low if s.low is not None else -math.inf
    hi = s.high if s.high is not None else math.inf
    if (v <= lo if s.low_open else v < lo) or v > hi:
        bracket = f"{'(' if s.low_open else '['}{_bound(s, lo)}, {_bound(s, hi)}]"
        return f"'{name}' = {value!r} is out of range {bracket}{' or 0' if s.zero_ok else ''}"
    return ""


def descriptor_fields(s: ParamSpec) -> dict[str, Any]:
    """What the ROS ``ParameterDescriptor`` of ``s`` carries: ``description`` (with the range and
    "read-only"), ``read_only``, and ``float_range`` / ``int_range`` as ``(from, to)`` where
    rclpy can check them (finite bounds; an open lower bound, ``zero_ok`` and ``inf_ok`` are
    left to the on-set validator, the descriptor then covers the closed hull)."""
    out: dict[str, Any] = {"read_only": not s.live}
    rng = "" if s.kind in (bool,) or (s.kind is str and s.choices is None) else f" [{range_text(s)}]"
    out["description"] = s.description + rng + ("" if s.live else " (read-only: read at start)")
    if s.kind in (int, float) and s.low is not None and s.high is not None and math.isfinite(s.high) \
            and not s.inf_ok:
        lo = min(0.0, s.low) if s.zero_ok else s.low
        if s.kind is float:
            out["float_range"] = (float(lo), float(s.high))
        else:
            out["int_range"] = (int(lo), int(s.high))
    return out


def by_name(specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    """``{name: spec}`` (a name twice is a programming error)."""
    out: dict[str, ParamSpec] = {}
    for s in specs:
        assert s.name not in out, f"parameter {s.name!r} specified twice"
        out[s.name] = s
    return out


def shown(s: ParamSpec, value: Any) -> str:
    """A default value as the tables show it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(f'"{v}"' for v in value) + "]"
    if s.kind is float:
        return fmt(float(value))
    return str(value)


def _esc(text: str) -> str:
    return text.replace("|", "\\|")


def markdown_table(specs: Iterable[ParamSpec], defaults: Mapping[str, Any]) -> str:
    """The parameter table of a node's docs page: name, type, default, range, live / read-only, meaning."""
    rows = ["| parameter | type | default | range | at run time | meaning |", "| --- | --- | --- | --- | --- | --- |"]
    for s in specs:
        kind = "string[]" if s.kind is list else s.kind.__name__
        rows.append(f"| `{s.name}` | {kind} | {shown(s, defaults[s.name])} | {_esc(range_text(s))} | "
                    f"{'live' if s.live else 'read-only'} | {_esc(s.description)} |")
    return "\n".join(rows)


def replace_table(page: str, table: str, tag: str = "parameters") -> str:
    """``page`` with the text between ``<!-- {tag}:begin -->`` and ``<!-- {tag}:end -->`` replaced
    by ``table`` (ValueError when the markers are missing)."""
    begin, end = f"<!-- {tag}:begin -->", f"<!-- {tag}:end -->"
    i, j = page.find(begin), page.find(end)
    if i < 0 or j < i:
        raise ValueError(f"markers {begin} … {end} not found")
    return page[:i + len(begin)] + "\n" + table + "\n" + page[j:]


def table_in(page: str, tag: str = "parameters") -> str:
    """The text between the markers of :func:`replace_table` (stripped)."""
    begin, end = f"<!-- {tag}:begin -->", f"<!-- {tag}:end -->"
    i, j = page.find(begin), page.find(end)
    if i < 0 or j < i:
        raise ValueError(f"markers {begin} … {end} not found")
    return page[i + len(begin):j].strip()
