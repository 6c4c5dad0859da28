"""planner_node whose plan never returns and never looks at ``should_stop`` (issue 26 item 1: the
optimizer's unbounded loop with ``optimize_waypoints 1e9``): prints ``stuck in plan`` and spins
in a loop. Everything else is the real node (``cdpr_planner.planner_node.main``); the test
checks that SIGINT/SIGTERM still end the process with code 0 (the worker is abandoned, not
joined)."""
import sys
import time

from cdpr_planner import planner_node as pn
from cdpr_planner.rrt_star import AfgRrtStar


class _StuckPlanner(AfgRrtStar):
    """The planner the node answers requests with; the warm-up (cdpr_planner.warmup, its own
    import of AfgRrtStar) still runs a real plan before "ready"."""

    def plan(self, *args, **kwargs):
        print("stuck in plan", flush=True)
        while True:            # like `while len(at) - 2 < n` with n = 1e9: no should_stop, no end
            time.sleep(0.01)


pn.AfgRrtStar = _StuckPlanner
sys.exit(pn.main())
