"""ROS side of :mod:`cdpr_model.params`: declare a node's parameters from their specs and
validate every set against them (issue 26 item 1).

:func:`declare` gives each parameter its descriptor (description with the range, ``read_only``,
``FloatingPointRange`` / ``IntegerRange``); :func:`check_set` is the body of an on-set callback:
read-only parameters are refused ("read at start"), every value is checked with its spec, then
``extra(merged)`` (cross-field rules, a scenario that must load, ...) sees the merged values.
:func:`start_problems` checks the values a node got at start (a parameter file or ``-p``) and
:func:`refuse_at_start` stops the node with BAD_PARAMETER.
"""
from __future__ import annotations

from typing import Any, Callable, Iterable, Mapping

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node

from .errors import CdprError
from .params import ParamSpec, by_name, descriptor_fields

Extra = Callable[[dict[str, Any], dict[str, Any]], str]


def descriptor(s: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of ``s``."""
    f = descriptor_fields(s)
    d = ParameterDescriptor(description=f["description"], read_only=bool(f["read_only"]))
    if "float_range" in f:
        lo, hi = f["float_range"]
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    elif "int_range" in f:
        lo, hi = f["int_range"]
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
    return d


def declare(node: Node, specs: Iterable[ParamSpec], defaults: Mapping[str, Any]) -> dict[str, Any]:
    """Declare every spec with its default (overridden by ``--ros-args -p`` / a parameter file);
    returns ``{name: value}`` as the node got them."""
    out: dict[str, Any] = {}
    for s in specs:
        out[s.name] = node.declare_parameter(s.name, defaults[s.name], descriptor(s)).value
    return out


def start_problems(specs: Iterable[ParamSpec], values: Mapping[str, Any]) -> str:
    """The first problem of the start values ("" when every one is valid)."""
    for s in specs:
        why = s.problem(values[s.name])
        if why:
            return why
    return ""


def refuse_at_start(node_name: str, why: str) -> None:
    """Raise the start error of a bad parameter value (``run_node`` / ``main``: ``error
    [BAD_PARAMETER]``, exit 2 — the code rclpy's own range check at declaration gets too)."""
    if why:
        raise CdprError(f"{node_name} parameters: {why}", code="BAD_PARAMETER")


def check_set(node: Node, specs: Iterable[ParamSpec], params: list[Any], extra: Extra | None = None) -> SetParametersResult:
    """Validate a ``ros2 param set`` as a whole (the on-set callback's body): unknown names are
    left to rclpy (``use_sim_time``), read-only ones refused, every value checked with its spec,
    then ``extra(new, merged)`` with the new values and all values after the set."""
    table = by_name(specs)
    new = {p.name: p.value for p in params}
    for name, value in new.items():
        s = table.get(name)
        if s is None:
            continue
        if not s.live:
            return SetParametersResult(successful=False, reason=f"'{name}' is read-only (read at start)")
        why = s.problem(value)
        if why:
            return SetParametersResult(successful=False, reason=why)
    if extra is not None:
        merged = {n: new[n] if n in new else node.get_parameter(n).value for n in table}
        why = extra(new, merged)
        if why:
            return SetParametersResult(successful=False, reason=why)
    return SetParametersResult(successful=True)
