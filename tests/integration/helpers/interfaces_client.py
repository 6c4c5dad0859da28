#!/usr/bin/env python3
"""Client process for the interface round-trip tests.

    interfaces_client.py plan REQUEST_JSON OUT_JSON [--service NAME] [--timeout S]
    interfaces_client.py evaluate REQUEST_JSON OUT_JSON [--service NAME] [--timeout S]

REQUEST_JSON is a file holding the request as nested dicts/lists keyed by field name (the
layout msg_to_dict produces). The response is written to OUT_JSON in the same layout, then
"DONE" is printed. Exit code 3 if the service does not answer within --timeout seconds.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from cdpr_interfaces.srv import EvaluatePose, PlanPath


def msg_to_dict(msg: Any) -> Any:
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: msg_to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ("array", "ndarray"):
        return [msg_to_dict(x) for x in msg]
    return msg


def fill(msg: Any, data: dict) -> Any:
    """Set the fields named in ``data`` on ``msg`` (nested messages and message lists too)."""
    fields = msg.get_fields_and_field_types()
    for name, value in data.items():
        if name not in fields:
            raise KeyError(f"{type(msg).__name__} has no field {name!r}")
        current = getattr(msg, name)
        if isinstance(value, dict):
            fill(current, value)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            element_type = _sequence_element_class(msg, name)
            setattr(msg, name, [fill(element_type(), v) for v in value])
        else:
            setattr(msg, name, value)
    return msg


def _sequence_element_class(msg: Any, field: str) -> type:
    spec = msg.get_fields_and_field_types()[field]  # e.g. "sequence<cdpr_interfaces/Obstacle>"
    inner = spec[spec.index("<") + 1: spec.rindex(">")].split(",")[0]
    package, name = inner.split("/")
    module = __import__(f"{package}.msg", fromlist=[name])
    return getattr(module, name)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("kind", choices=["plan", "evaluate"])
    parser.add_argument("request_json", type=Path)
    parser.add_argument("out_json", type=Path)
    parser.add_argument("--service")
    parser.add_argument("--timeout", type=float, default=30.0)
    args = parser.parse_args()
    srv_type = PlanPath if args.kind == "plan" else EvaluatePose
    service = args.service or ("/cdpr/plan_path" if args.kind == "plan" else "/cdpr/evaluate_pose")
    request = fill(srv_type.Request(), json.loads(args.request_json.read_text()))

    rclpy.init()
    node = rclpy.create_node("interfaces_client")
    try:
        client = node.create_client(srv_type, service)
        deadline = time.monotonic() + args.timeout
        while not client.wait_for_service(timeout_sec=0.2):
            if time.monotonic() > deadline:
                print(f"service {service} not available within {args.timeout} s", file=sys.stderr)
                return 3
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=max(0.1, deadline - time.monotonic()))
        if not future.done():
            print(f"no response from {service} within {args.timeout} s", file=sys.stderr)
            return 3
        args.out_json.write_text(json.dumps(msg_to_dict(future.result())))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print("DONE", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
