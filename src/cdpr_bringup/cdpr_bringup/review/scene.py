"""The scene-change report of a run (summary key ``scene``, docs/recording.md): the planning
scene's versions (``/cdpr/planning_scene``), the controller's SCENE_CHANGED stops
(``ControllerStatus.last_scene_stop``), the plans and the scene version each used
(``/cdpr/plan_events``) and the replans (plans answered after the first scene-change stop)."""
from __future__ import annotations

from typing import Any

from .common import BagContents, plan_events


def scene_block(contents: BagContents) -> dict[str, Any]:
    """The ``scene`` block of the summary (JSON-ready)."""
    versions: list[tuple[int, int, list[str]]] = []            # (version, log time, obstacle ids)
    for rec in contents.get("/cdpr/planning_scene"):
        m = rec.msg
        versions.append((int(m.version), int(rec.t_ns), [str(o.id) for o in m.obstacles]))
    changes = []
    for (va, _, ia), (vb, tb, ib) in zip(versions, versions[1:]):
        if vb == va:
            continue
        changes.append({"version": vb, "time_ns": tb, "added": [i for i in ib if i not in ia],
                        "removed": [i for i in ia if i not in ib]})
    stops: list[dict[str, Any]] = []
    seen = set()
    for rec in contents.get("/cdpr/controller_status"):
        text = str(getattr(rec.msg, "last_scene_stop", "") or "")
        if text and text not in seen:
            seen.add(text)
            stops.append({"time_ns": int(rec.t_ns), "text": text,
                          "scene_version": int(getattr(rec.msg, "scene_version", 0))})
    plans = [{"request": e.get("request"), "error_code": e.get("error_code"),
              "scene_version": (e.get("stats") or {}).get("scene_version"),
              "start": (e.get("query") or {}).get("start_used")}
             for e in plan_events(contents) if e.get("event") == "response"]
    responses = [r for r in contents.get("/cdpr/plan_events") if '"event": "response"' in str(r.msg.data)]
    first_stop = stops[0]["time_ns"] if stops else None
    replans = 0 if first_stop is None else sum(1 for r in responses if r.t_ns > first_stop)
    return {"versions": [v for v, _, _ in versions], "changes": changes, "scene_stops": stops,
            "plans": plans, "replans": replans}


def scene_lines(block: dict[str, Any]) -> list[str]:
    """The review's text lines for the block (none when the scene never changed)."""
    if not block.get("changes") and not block.get("scene_stops"):
        return []
    ch = ", ".join(f"v{c['version']} ({', '.join([*(f'+{i}' for i in c['added']), *(f'-{i}' for i in c['removed'])]) or 'moved'})"
                   for c in block["changes"]) or "none recorded"
    lines = [f"  scene            : versions {block['versions']}; changes {ch}"]
    for s in block["scene_stops"]:
        lines.append(f"  scene stop       : {s['text']}")
    used = ", ".join(f"v{p['scene_version']}" for p in block["plans"] if p.get("scene_version") is not None)
    lines.append(f"  replans          : {block['replans']} (plans in scene {used or 'n/a'})")
    return lines
