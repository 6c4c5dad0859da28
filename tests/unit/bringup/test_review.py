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
    # margins: capacity alternates 0.2 / 0.4 over 51 samples (26 x 0.2, 25 x 0.4)
    ex = s["margins"]["executed"]
    assert ex["samples"] == 51
    assert ex["mean_capacity"] == pytest.approx((26 * 0.2 + 25 * 0.4) / 51)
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
    assert (bag / "summary.json").is_file() and len(s["plots"]) == 4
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
