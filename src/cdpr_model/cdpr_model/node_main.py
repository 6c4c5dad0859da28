"""One ``main()`` for the suite's single-threaded nodes (model, controller, viz): init, build,
spin, clean shutdown.

Ctrl-C (also while callbacks still fire and the context is already invalid) ends with exit
code 0; a start-up :class:`~cdpr_model.errors.CdprError` (bad robot file, unknown scenario,
port taken, ...) prints ``<name>: error [<code>]: <message>`` on stderr and returns 2. This
module imports rclpy; the rest of ``cdpr_model``'s core does not.
"""
from __future__ import annotations

import sys
from typing import Any, Callable

from .errors import CdprError


def run_node(name: str, make_node: Callable[[], Any], args: list[str] | None = None) -> int:
    """Spin the node ``make_node()`` until Ctrl-C / shutdown; the process exit code."""
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except CdprError as exc:
        print(f"{name}: error [{exc.code}]: {exc}", file=sys.stderr, flush=True)
        return 2
    except ParameterException as exc:     # e.g. a --ros-args -p value of the wrong type or out of range
        print(f"{name}: error [BAD_PARAMETER]: {exc}", file=sys.stderr, flush=True)
        return 2
    except Exception:  # noqa: BLE001 - during Ctrl-C the context may already be invalid
        if rclpy.ok():
            raise
    finally:
        try:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
        except Exception:  # noqa: BLE001 - shutting down anyway
            pass
    return 0
