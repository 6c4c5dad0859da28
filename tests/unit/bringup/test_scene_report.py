"""The review's scene-change report and the demo's intrusion boxes, on hand-made inputs whose
answers are known: versions and the obstacles added / removed between them, the distinct
SCENE_CHANGED stops, the plans after the first stop (replans); boxes at arc-length fractions of
a path computed by hand."""
from __future__ import annotations

import json
from types import SimpleNamespace as NS

import pytest

from cdpr_bringup.demo import intrusion_candidates
from cdpr_bringup.review.common import BagContents, Recorded
from cdpr_bringup.review.scene import scene_block, scene_lines


def _scene(version, ids):
    return NS(version=version, scenario="icra2021", obstacles=[NS(id=i) for i in ids])


def _status(text, version):
    return NS(last_scene_stop=text, scene_version=version)


def _event(doc):
    return NS(data=json.dumps(doc))


def test_scene_block_reports_versions_changes_stops_and_replans(tmp_path):
    c = BagContents(path=tmp_path, finalized=True)
    c.messages["/cdpr/planning_scene"] = [Recorded(10, _scene(1, ["a", "b"])), Recorded(50, _scene(2, ["a", "b", "x"])),
                                          Recorded(90, _scene(3, ["a", "x"]))]
    stop = "SCENE_CHANGED: scene v2: obstacle 'x' is on the remaining trajectory at platform centre [1, 2, 0.1]"
    c.messages["/cdpr/controller_status"] = [Recorded(40, _status("", 1)), Recorded(55, _status(stop, 2)),
                                             Recorded(60, _status(stop, 2)), Recorded(95, _status(stop, 3))]
    c.messages["/cdpr/plan_events"] = [
        Recorded(20, _event({"event": "request", "request": 1})),
        Recorded(30, _event({"event": "response", "request": 1, "error_code": 0, "stats": {"scene_version": 1},
                             "query": {"start_used": [1.8, 0.4, 0.1]}})),
        Recorded(70, _event({"event": "response", "request": 2, "error_code": 0, "stats": {"scene_version": 2},
                             "query": {"start_used": [1.8, 1.9, 0.4]}})),
    ]
    b = scene_block(c)
    assert b["versions"] == [1, 2, 3]
    assert b["changes"] == [{"version": 2, "time_ns": 50, "added": ["x"], "removed": []},
                            {"version": 3, "time_ns": 90, "added": [], "removed": ["b"]}]
    assert b["scene_stops"] == [{"time_ns": 55, "text": stop, "scene_version": 2}]       # once, though repeated
    assert [p["scene_version"] for p in b["plans"]] == [1, 2] and b["plans"][1]["start"] == [1.8, 1.9, 0.4]
    assert b["replans"] == 1                                       # the response at 70 > the stop at 55
    text = "\n".join(scene_lines(b))
    assert "versions [1, 2, 3]" in text and "v2 (+x), v3 (-b)" in text and stop in text and "replans          : 1" in text


def test_no_scene_change_means_no_lines(tmp_path):
    c = BagContents(path=tmp_path, finalized=True)
    c.messages["/cdpr/planning_scene"] = [Recorded(10, _scene(1, ["a"]))]
    b = scene_block(c)
    assert b["changes"] == [] and b["replans"] == 0 and scene_lines(b) == []


def test_intrusion_boxes_sit_on_the_path_at_the_given_arc_fractions():
    path = [[0.0, 0.0, 0.1], [1.0, 0.0, 0.1], [1.0, 3.0, 0.1]]          # arc length 4
    boxes = intrusion_candidates(path, fractions=(0.5, 0.25, 0.5, 1.0), size=0.3)
    assert [b["position"] for b in boxes] == [pytest.approx([1.0, 1.0, 0.1]), pytest.approx([1.0, 0.0, 0.1]),
                                              pytest.approx([1.0, 3.0, 0.1])]   # the duplicate 0.5 once
    assert all(b["id"] == "intruder" and b["shape"] == "box" and b["dimensions"] == [0.3] * 3 for b in boxes)
    assert intrusion_candidates([[0.0, 0.0, 0.0]]) == []


def test_cdpr_go_replan_options(capsys):
    from cdpr_bringup.go import DEFAULT_MAX_REPLANS, EXIT_BAD_ARGUMENTS, EXIT_CODES, main, parser
    args = parser().parse_args(["1.8", "3.6", "0.1", "--replan"])
    assert args.replan and args.max_replans == DEFAULT_MAX_REPLANS
    assert parser().parse_args(["1", "2", "3"]).replan is False
    assert main(["1.8", "3.6", "0.1", "--replan", "--max-replans", "-1"]) == EXIT_BAD_ARGUMENTS
    assert "--max-replans must be >= 0" in capsys.readouterr().err
    assert {5, 6} <= set(EXIT_CODES) and "no path in the changed scene" in EXIT_CODES[5]
