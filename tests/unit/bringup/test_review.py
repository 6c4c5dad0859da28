"""cdpr-review on synthetic bags whose true values are known in closed form (see conftest)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cdpr_bringup import review as rv

DOC = Path(__file__).resolve().parents[3] / "docs" / "recording.md"


def test_review_of_complete_run(synthetic, tmp_path, capsys):
    bag = tmp_path / "run"
    synthetic.write_run(bag)
    rc = rv.main([str(bag)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "SUCCESS" in out and "summary.json" in out
    s = json.loads((bag / "summary.json").read_text())
    assert s["success"] is True and s["plan_succeeded"] is True and s["execution_succeeded"] is True
    assert s["bag"]["finalized"] is True
    assert s["bag"]["missing_topics"] == ["/cdpr/cable_lengths", "/diagnostics"]
    assert s["bag"]["topics"]["/cdpr/joint_states"]["count"] == 501
    # planning statistics come through from the plan response
    assert s["planning"]["stats"]["iterations"] == 321
    assert s["planning"]["error_name"] == "SUCCESS"
    assert s["planning"]["planned_path_length_m"] == pytest.approx(3.2, abs=1e-12)
    # tracking computed from the bag: measured = desired + a constant offset per cable
    oracle_rms = float(np.sqrt(np.mean(synthetic.OFFSETS ** 2)))
    assert s["tracking"]["bag_rms_m"] == pytest.approx(oracle_rms, rel=1e-6)
    assert s["tracking"]["bag_max_m"] == pytest.approx(0.008, rel=1e-6)
    assert s["tracking"]["samples"] in (500, 501)
    assert s["tracking"]["controller_rms_m"] == 0.0049
    assert s["tracking"]["measured_topic"] == "/cdpr/joint_states"  # no /cdpr/cable_lengths in this bag
    # tensions: 20 + k + 10 t/T, one sample at 0.5 N
    te = s["tensions"]
    assert te["min_n"] == 0.5 and te["max_n"] == pytest.approx(37.0)
    assert te["below_min_samples"] == 1 and te["above_max_samples"] == 0
    assert (te["t_min_n"], te["t_max_n"]) == (1.0, 86.0)
    # margins: capacity alternates 0.2 / 0.4 over 51 samples evenly spaced along the path: the
    # arc-length mean (trapezoid, issue 22) is 0.3; the sample mean (26 x 0.2 + 25 x 0.4) / 51 is not
    ex = s["margins"]["executed"]
    assert ex["samples"] == 51
    assert ex["mean_capacity"] == pytest.approx(0.3, abs=1e-9)
    assert ex["min_capacity"] == pytest.approx(0.2) and ex["mean_dexterity"] == pytest.approx(0.1)
    assert s["margins"]["planned"]["mean_capacity"] == 0.31
    assert s["clearances"]["planned_min_cable_obstacle_m"] == 0.041
    assert s["clearances"]["executed_min_cable_obstacle_m"] == 0.038
    assert s["executed_path"]["final_position"] == pytest.approx([1.8, 3.6, 0.1])
    assert s["executed_path"]["final_distance_to_planned_goal_m"] == pytest.approx(0.0, abs=1e-9)
    assert s["controller"]["final_state"] == "SUCCEEDED" and s["controller"]["faults"] == []
    # plots are real PNGs
    assert sorted(s["plots"]) == ["cable_lengths.png", "margins.png", "scene_3d.png", "tensions.png"]
    for name in s["plots"]:
        data = (bag / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_partial_bag_reports_missing_topics(synthetic, tmp_path):
    bag = tmp_path / "partial"
    synthetic.write_run(bag, topics={"/cdpr/joint_states", "/clock"})
    s = rv.review(bag, plots=True)
    assert s["success"] is False
    assert s["planning"]["available"] is False and s["controller"]["available"] is False
    assert "/cdpr/plan_events" in s["bag"]["missing_topics"]
    assert any("controller_status" in n for n in s["notes"])
    assert s["tracking"]["bag_rms_m"] is None
    assert s["tensions"]["max_n"] == pytest.approx(37.0)
    assert (bag / "summary.json").is_file() and len(s["plots"]) == 4, s["notes"]
    assert rv.main([str(bag), "--no-plots", "--quiet"]) == 1


def test_unfinalized_bag_is_reviewed(synthetic, tmp_path):
    bag = tmp_path / "killed"
    synthetic.write_run(bag, finalize=False)
    s = rv.review(bag, plots=False)
    assert s["bag"]["finalized"] is False
    assert any("not finalized" in n for n in s["notes"])
    assert s["bag"]["topics"]["/cdpr/joint_states"]["count"] == 501
    assert s["success"] is True


def test_not_a_bag(tmp_path, capsys):
    assert rv.main([str(tmp_path / "nothing")]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert rv.main([str(tmp_path / "empty")]) == 2


def test_summary_keys_are_documented(synthetic, tmp_path):
    """Every key of summary.json (nested, except per-topic and stats entries) is in docs/recording.md."""
    bag = tmp_path / "doc"
    synthetic.write_run(bag)
    s = rv.review(bag, plots=False)
    doc = DOC.read_text()

    def keys(d, prefix=""):
        for k, v in d.items():
            if prefix in ("bag.topics.", "planning.stats.", "bag.unexpected_types."):
                continue
            yield prefix + k
            if isinstance(v, dict):
                yield from keys(v, prefix + k + ".")

    missing = [k for k in keys(s) if f"`{k}`" not in doc]
    assert missing == []


def test_flat_plan_response_event(synthetic, tmp_path):
    """The planner may publish a flat response summary (no nested stats): its numbers are the stats."""
    import json as _json

    from cdpr_bringup.bagdir import BagWriter
    ts = synthetic.ts
    S = "std_msgs/msg/String"
    with BagWriter(tmp_path / "flat") as w:
        w.add_topic("/cdpr/plan_events", S)
        doc = {"event": "response", "request": 1, "error_code": 10, "message": "no path", "iterations": 5000,
               "total_time": 30.5, "smoothed_poses": 0}
        w.write("/cdpr/plan_events", bytes(ts.serialize_cdr(ts.types[S](data=_json.dumps(doc)), S)), 1)
    s = rv.review(tmp_path / "flat", plots=False)
    assert s["planning"]["error_name"] == "NO_PATH_FOUND" and s["planning"]["success"] is False
    assert s["planning"]["stats"] == {"iterations": 5000, "total_time": 30.5, "smoothed_poses": 0}
    assert s["success"] is False


# -- planning statistics, margins along the path, cable lengths on sim time ------------------------
_STAT_KEYS = {  # summary key -> PlannerStats field (the conftest's PLAN_STATS is the oracle)
    "seed": "seed", "objective": "objective", "planning_time_s": "planning_time",
    "postprocess_time_s": "postprocess_time", "timing_time_s": "timing_time", "total_time_s": "total_time",
    "iterations": "iterations", "tree_size": "tree_size", "state_checks": "state_checks",
    "motion_checks": "motion_checks", "margin_evaluations": "margin_evaluations", "best_cost": "best_cost",
    "raw_path_nodes": "raw_path_nodes", "smoothed_path_nodes": "smoothed_path_nodes",
    "raw_path_length_m": "raw_path_length", "path_length_m": "path_length",
    "trajectory_duration_s": "trajectory_duration"}


def test_planning_stats_in_summary_and_text(synthetic, tmp_path, capsys):
    bag = tmp_path / "stats"
    synthetic.write_run(bag)
    assert rv.main([str(bag), "--no-plots"]) == 0
    out = capsys.readouterr().out
    p = json.loads((bag / "summary.json").read_text())["planning"]
    for key, field_name in _STAT_KEYS.items():
        assert p[key] == synthetic.PLAN_STATS[field_name], key
    assert p["trajectory_points"] == synthetic.TRAJ_POINTS
    # the query: what was requested and what the planner used (scenario default start)
    assert p["query"] == synthetic.PLAN_QUERY
    assert p["scenario"] == "icra2021"
    assert p["start"] == [1.8, 0.4, 0.1, 0.0, 0.0, 0.0, 1.0] and p["goal"] == [1.8, 3.6, 0.1, 0.0, 0.0, 0.0, 1.0]
    s = json.loads((bag / "summary.json").read_text())
    assert s["margins"]["planned"]["mean_global_index"] == 0.40
    assert s["clearances"]["planned_min_cable_cable_m"] == 0.03
    # the printed summary shows them instead of n/a
    for text in ("total 1.5 s", "search 1.25 s", "post-processing 0.2 s", "time parameterization 0.05 s",
                 "321 iterations", "tree 150 nodes", "4000 state / 900 motion checks", "12000 margin evaluations",
                 "raw 40 nodes 3.5 m", "smoothed 6 knots 3.2 m", "trajectory 5 s, 51 points",
                 "scenario icra2021", "start [1.800, 0.400, 0.100]", "seed 7", "objective combined",
                 "gammaC mean 0.31 min 0.12", "cable-cable planned 0.03 m"):
        assert text in out, text


def test_flat_event_fallbacks(synthetic, tmp_path):
    """Without a stats object the flat numbers are used, and the bag's own messages fill the rest."""
    from cdpr_bringup.bagdir import BagWriter
    ts = synthetic.ts
    S = "std_msgs/msg/String"
    bag = tmp_path / "fallback"
    synthetic.write_run(bag, topics={"/cdpr/planned_path", "/cdpr/cable_trajectory"})
    # a second bag: the same path and trajectory plus a stats-less response event
    src = rv.load_bag(bag)
    with BagWriter(tmp_path / "fb2") as w:
        w.add_topic("/cdpr/plan_events", S)
        doc = {"event": "response", "error_code": 0, "message": "ok", "iterations": 77, "total_time": 2.5,
               "query": {"seed": 5, "objective": "capacity", "scenario": "empty"}}
        w.write("/cdpr/plan_events", bytes(ts.serialize_cdr(ts.types[S](data=json.dumps(doc)), S)), 1)
    s2 = rv.review(tmp_path / "fb2", plots=False)["planning"]
    assert (s2["iterations"], s2["total_time_s"], s2["planning_time_s"]) == (77, 2.5, None)
    assert (s2["seed"], s2["objective"], s2["scenario"]) == (5, "capacity", "empty")
    assert s2["path_length_m"] is None and s2["trajectory_duration_s"] is None and s2["trajectory_points"] is None
    # the first bag has no plan event at all: path length and duration come from the messages
    s1 = rv.summarize(src)["planning"]
    assert s1["path_length_m"] == pytest.approx(3.2, abs=1e-12)
    assert s1["trajectory_duration_s"] == pytest.approx(synthetic.DURATION, abs=1e-9)
    assert s1["trajectory_points"] == synthetic.TRAJ_POINTS


def test_executed_margins_placed_by_sim_stamp_along_the_path(synthetic, tmp_path):
    """Margins at sim time SIM_T0 + 0.1 i, platform at y = 0.4 + 3.2 t/T: arc length 0.064 i."""
    bag = tmp_path / "marg"
    synthetic.write_run(bag)
    c = rv.load_bag(bag)
    series, why = rv.executed_margin_series(c, c.get("/cdpr/controller_status"))
    assert why == "" and series.source == "/cdpr/margins"
    i = np.arange(51)
    np.testing.assert_allclose(series.t, 0.1 * i, atol=1e-6)
    np.testing.assert_allclose(series.s, 3.2 * 0.1 * i / synthetic.DURATION, atol=1e-6)
    np.testing.assert_allclose(series.capacity, np.where(i % 2 == 0, 0.2, 0.4))
    s = rv.summarize(c)
    assert s["controller"]["trajectory_start_stamp_s"] == pytest.approx(synthetic.SIM_T0, abs=1e-6)
    assert s["margins"]["executed"]["source"] == "/cdpr/margins"


def test_executed_margins_recomputed_without_margins_topic(synthetic, tmp_path):
    from cdpr_model import RobotModel
    bag = tmp_path / "nomarg"
    synthetic.write_run(bag, topics={"/cdpr/platform_pose", "/cdpr/controller_status", "/cdpr/cable_trajectory",
                                     "/cdpr/joint_states"})
    s = rv.review(bag, plots=False)
    ex = s["margins"]["executed"]
    assert ex["source"] == "/cdpr/platform_pose + cdpr_model" and ex["samples"] == 51
    t = 0.1 * np.arange(51)
    poses = np.column_stack([np.full(51, 1.8), 0.4 + 3.2 * t / synthetic.DURATION, np.full(51, 0.1),
                             np.zeros((51, 3)), np.ones(51)])
    oracle = RobotModel.default().margins(poses)
    # mean by arc length (trapezoid over the evenly spaced samples, issue 22)
    cap = np.asarray(oracle.capacity, dtype=float)
    assert ex["mean_capacity"] == pytest.approx(float((cap.sum() - 0.5 * (cap[0] + cap[-1])) / (cap.size - 1)), rel=1e-9)
    assert ex["min_dexterity"] == pytest.approx(float(np.min(oracle.dexterity)), rel=1e-9)


def test_planned_margins_recomputed_along_planned_path(synthetic, tmp_path):
    from cdpr_model import RobotModel
    bag = tmp_path / "planned"
    synthetic.write_run(bag)
    c = rv.load_bag(bag)
    series, why = rv.planned_margin_series(c)
    assert why == ""
    np.testing.assert_allclose(series.s, np.linspace(0.0, 3.2, 33), atol=1e-12)
    y = 0.4 + 3.2 * np.linspace(0.0, 1.0, 33)
    poses = np.column_stack([np.full(33, 1.8), y, np.full(33, 0.1), np.zeros((33, 3)), np.ones(33)])
    oracle = RobotModel.default().margins(poses)
    np.testing.assert_allclose(series.capacity, oracle.capacity, rtol=1e-12)
    np.testing.assert_allclose(series.dexterity, oracle.dexterity, rtol=1e-12)
    pp = rv.summarize(c)["margins"]["planned_path"]
    assert pp["samples"] == 33
    cap = np.asarray(oracle.capacity, dtype=float)      # mean by arc length (trapezoid), issue 22
    assert pp["mean_capacity"] == pytest.approx(float((cap.sum() - 0.5 * (cap[0] + cap[-1])) / (cap.size - 1)),
                                                rel=1e-12)
    assert pp["min_dexterity"] == pytest.approx(float(oracle.dexterity.min()), rel=1e-12)
    assert pp["wrench_feasible_fraction"] == pytest.approx(float(np.mean(oracle.wrench_feasible)))


def test_planned_margins_skipped_without_cdpr_model(synthetic, tmp_path, monkeypatch):
    import sys
    bag = tmp_path / "nomodel"
    synthetic.write_run(bag)
    monkeypatch.setitem(sys.modules, "cdpr_model", None)   # import cdpr_model -> ImportError
    s = rv.review(bag, plots=True)
    assert s["margins"]["planned_path"] is None
    assert any("cdpr_model not importable" in n and "no planned margin curve" in n for n in s["notes"])
    assert "margins.png" in s["plots"] and (bag / "margins.png").stat().st_size > 10_000
    assert s["margins"]["executed"]["samples"] == 51   # from /cdpr/margins, no model needed


def test_cable_length_error_on_trajectory_time(synthetic, tmp_path):
    """Encoder = desired + OFFSETS, geometric = desired + GEO_OFFSETS, desired linear in time:
    any error in the time base would show as 0.04 m/s x the misalignment."""
    bag = tmp_path / "lengths"
    synthetic.write_run(bag, cable_lengths=True)
    c = rv.load_bag(bag)
    enc = rv.length_series(c, "/cdpr/joint_states")
    assert enc.names == [f"cable_{k + 1}" for k in range(synthetic.M)]
    np.testing.assert_allclose(enc.t, 0.01 * np.arange(501), atol=1e-6)
    assert enc.inside.sum() in (500, 501)
    np.testing.assert_allclose(enc.error, np.tile(synthetic.OFFSETS, (501, 1)), atol=1e-9)
    geo = rv.length_series(c, "/cdpr/cable_lengths")
    np.testing.assert_allclose(geo.error, np.tile(synthetic.GEO_OFFSETS, (len(geo.t), 1)), atol=1e-9)
    s = rv.review(bag, plots=True)
    tr = s["tracking"]
    assert tr["measured_topic"] == "/cdpr/cable_lengths"
    assert tr["bag_rms_m"] == pytest.approx(float(np.sqrt(np.mean(synthetic.GEO_OFFSETS ** 2))), rel=1e-6)
    np.testing.assert_allclose(tr["per_cable_rms_m"], np.abs(synthetic.GEO_OFFSETS), rtol=1e-6)
    np.testing.assert_allclose(tr["per_cable_max_m"], np.abs(synthetic.GEO_OFFSETS), rtol=1e-6)
    assert tr["encoder_rms_m"] == pytest.approx(float(np.sqrt(np.mean(synthetic.OFFSETS ** 2))), rel=1e-6)
    assert tr["encoder_max_m"] == pytest.approx(0.008, rel=1e-6)
    np.testing.assert_allclose(tr["encoder_mean_offset_m"], synthetic.OFFSETS, rtol=1e-6)
    assert "/cdpr/cable_lengths" not in s["bag"]["missing_topics"]
    assert sorted(s["plots"]) == ["cable_lengths.png", "margins.png", "scene_3d.png", "tensions.png"]


def test_whole_recording_is_complete(synthetic, tmp_path):
    bag = tmp_path / "whole"
    synthetic.write_run(bag)
    rec = rv.review(bag, plots=False)["recording"]
    assert rec["complete"] and rec["problems"] == []
    assert rec["executed_start_offset_m"] == pytest.approx(0.0, abs=1e-12)
    assert rec["largest_pose_gap_s"] == pytest.approx(0.1, abs=1e-6)          # 10 Hz sim
    assert rec["largest_joint_state_gap_s"] == pytest.approx(0.01, abs=1e-6)  # 100 Hz sim


def test_recording_that_misses_the_start_is_flagged(synthetic, tmp_path, capsys):
    """Issue 10 item 4: the recorder subscribed 2 s (sim) into execution: the first executed
    pose is 3.2 m x 2/5 = 1.28 m along the path, and the run must not count as a success."""
    bag = tmp_path / "late"
    late = {"/cdpr/platform_pose", "/cdpr/joint_states", "/cdpr/margins", "/clock", "/cdpr/controller_status"}
    synthetic.write_run(bag, drop=lambda topic, t: topic in late and t < 2.0 - 1e-9)
    s = rv.review(bag, plots=False)
    assert s["plan_succeeded"] and s["execution_succeeded"]
    assert not s["success"] and not s["recording"]["complete"]
    assert s["recording"]["executed_start_offset_m"] == pytest.approx(1.28, abs=1e-9)
    assert any("starts 1.280 m from the planned start" in p for p in s["recording"]["problems"])
    assert any("misses messages" in p and "at the start" in p and "/cdpr/joint_states" in p
               for p in s["recording"]["problems"])
    assert rv.main([str(bag), "--no-plots"]) == 1
    assert "recording        : INCOMPLETE" in capsys.readouterr().out


def test_recording_with_lost_messages_is_flagged(synthetic, tmp_path):
    bag = tmp_path / "lossy"
    synthetic.write_run(bag, drop=lambda topic, t: topic == "/cdpr/joint_states" and 2.0 <= t < 2.5)
    s = rv.review(bag, plots=False)
    rec = s["recording"]
    assert not s["success"] and not rec["complete"]
    assert rec["executed_start_offset_m"] == pytest.approx(0.0, abs=1e-12)
    assert rec["largest_joint_state_gap_s"] == pytest.approx(0.51, abs=1e-6)
    (problem,) = rec["problems"]
    assert "/cdpr/joint_states misses messages: a gap of 0.510 s" in problem and "after trajectory time 1.990 s" in problem
