"""planner_node with a fault injected into a callback (for the exception-boundary test): the
plan-event publisher raises for requests whose ``scenario`` is ``__raise__``. Everything else is
the real node (``cdpr_planner.planner_node.main``)."""
import sys

from cdpr_planner import planner_node as pn

_real_event = pn.PlannerNode._event


def _event(self, doc):
    scenario = doc.get("scenario") or (doc.get("query") or {}).get("scenario")
    if scenario == "__raise__":
        raise RuntimeError("injected fault in the event publisher")
    return _real_event(self, doc)


pn.PlannerNode._event = _event
sys.exit(pn.main())
