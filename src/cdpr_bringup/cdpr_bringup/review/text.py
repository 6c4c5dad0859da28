"""Human-readable text of the summary (what ``cdpr-review`` prints)."""
from __future__ import annotations

from typing import Any

from .scene import scene_lines


def _fmt(x: Any, unit: str = "", digits: int = 4) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{digits}g}{unit}"
    return f"{x}{unit}"


def _fmt_mm(x_m: float | None) -> str:
    """A length [m] printed in mm (tracking errors are sub-millimetre)."""
    return "n/a" if x_m is None else f"{1e3 * float(x_m):.3g} mm"


def _fmt_xyz(pose: Any) -> str:
    """``[x, y, z]`` of a pose list (7 numbers) to the millimetre; yaw is left out (rarely set)."""
    if not isinstance(pose, list) or len(pose) < 3 or any(v is None for v in pose[:3]):
        return "n/a"
    return "[" + ", ".join(f"{float(v):.3f}" for v in pose[:3]) + "]"


def _margin_text(d: dict) -> str:
    """``gammaC mean .. min .., gammaD mean .. min ..`` of a margins block of the summary."""
    return (f"gammaC mean {_fmt(d['mean_capacity'])} min {_fmt(d['min_capacity'])}, "
            f"gammaD mean {_fmt(d['mean_dexterity'])} min {_fmt(d['min_dexterity'])}")


def _damage(bag: dict[str, Any]) -> str:
    """`` — DAMAGED: ...`` when the bag did not read whole (see the notes for where)."""
    integ = bag.get("integrity") or {}
    if integ.get("intact", True):
        return ""
    lost, expected = integ.get("lost_messages"), integ.get("expected_messages")
    if lost is None:
        return " — DAMAGED: an unknown number of messages lost (see notes)"
    return f" — DAMAGED: {lost} of {expected} messages lost (see notes)"


def format_summary(s: dict[str, Any]) -> str:
    """Human-readable text of :func:`summarize`'s result."""
    b, p, c = s["bag"], s["planning"], s["controller"]
    lines = [f"Run review: {b['path']}",
             f"  result           : {'SUCCESS' if s['success'] else 'FAILED'} "
             f"(plan: {p.get('error_name') or 'n/a'}, execution: {c.get('final_state') or 'n/a'})",
             f"  bag              : {b['message_count']} messages over {b['duration_s']:.2f} s, "
             f"{len(b['topics'])} topics{'' if b['finalized'] else ' (NOT finalized)'}{_damage(b)}"]
    if p["available"]:
        lines.append(f"  planning time    : total {_fmt(p.get('total_time_s'), ' s')} = search "
                     f"{_fmt(p.get('planning_time_s'), ' s')} + post-processing {_fmt(p.get('postprocess_time_s'), ' s')}"
                     f" + time parameterization {_fmt(p.get('timing_time_s'), ' s')} (wall clock)")
        lines.append(f"  search           : {_fmt(p.get('iterations'))} iterations, tree {_fmt(p.get('tree_size'))} "
                     f"nodes, {_fmt(p.get('state_checks'))} state / {_fmt(p.get('motion_checks'))} motion checks, "
                     f"{_fmt(p.get('margin_evaluations'))} margin evaluations, best cost {_fmt(p.get('best_cost'))}")
        lines.append(f"  planned path     : raw {_fmt(p.get('raw_path_nodes'))} nodes "
                     f"{_fmt(p.get('raw_path_length_m'), ' m')} -> smoothed {_fmt(p.get('smoothed_path_nodes'))} knots "
                     f"{_fmt(p.get('path_length_m'), ' m')} ({p['planned_path_poses']} poses on /cdpr/planned_path); "
                     f"trajectory {_fmt(p.get('trajectory_duration_s'), ' s')}, {_fmt(p.get('trajectory_points'))} points")
        lines.append(f"  query            : scenario {p.get('scenario') or 'n/a'}, start {_fmt_xyz(p.get('start'))}, "
                     f"goal {_fmt_xyz(p.get('goal'))}, seed {_fmt(p.get('seed'))}, objective {p.get('objective') or 'n/a'}")
    else:
        lines.append("  planning         : no plan response recorded")
    if p.get("message"):
        lines.append(f"                     message: {p['message']}")
    m = s["margins"]
    mp = m["planned"]
    lines.append(f"  margins planned  : {_margin_text(mp)}, "
                 f"gamma mean {_fmt(mp.get('mean_global_index'))} (planner statistics)")
    if m.get("planned_path"):
        pp = m["planned_path"]
        lines.append(f"                     recomputed at the {pp['samples']} poses of /cdpr/planned_path: "
                     f"{_margin_text(pp)}")
    ex_m = m["executed"]
    lines.append(f"  margins executed : {_margin_text(ex_m)} ({ex_m['samples']} samples"
                 f"{', ' + ex_m['source'] if ex_m.get('source') else ''})")
    t = s["tracking"]
    lines.append(f"  tracking error   : controller rms {_fmt_mm(t.get('controller_rms_m'))} max "
                 f"{_fmt_mm(t.get('controller_max_m'))}; from bag rms {_fmt_mm(t['bag_rms_m'])} max "
                 f"{_fmt_mm(t['bag_max_m'])} ({t['samples']} samples of {t.get('measured_topic') or 'n/a'})")
    if t.get("encoder_rms_m") is not None and t.get("measured_topic") != "/cdpr/joint_states":
        lines.append(f"                     encoder lengths (/cdpr/joint_states, incl. elastic stretch) - desired: "
                     f"rms {_fmt_mm(t['encoder_rms_m'])} max {_fmt_mm(t['encoder_max_m'])}")
    te = s["tensions"]
    lines.append(f"  tensions         : {_fmt(te['min_n'], ' N')} .. {_fmt(te['max_n'], ' N')} "
                 f"(bounds {te['t_min_n']:g} .. {te['t_max_n']:g} N; samples below {te['below_min_samples']}, "
                 f"above {te['above_max_samples']})")
    cl = s["clearances"]
    lines.append(f"  clearances       : cable-obstacle planned {_fmt(cl['planned_min_cable_obstacle_m'], ' m')} "
                 f"executed {_fmt(cl['executed_min_cable_obstacle_m'], ' m')}; platform-obstacle planned "
                 f"{_fmt(cl['planned_min_platform_obstacle_m'], ' m')} executed "
                 f"{_fmt(cl['executed_min_platform_obstacle_m'], ' m')}; cable-cable planned "
                 f"{_fmt(cl['planned_min_cable_cable_m'], ' m')}")
    lines.append(f"  faults           : {', '.join(c.get('faults') or []) or 'none'}")
    ex = s["executed_path"]
    lines.append(f"  executed path    : {ex['poses']} poses, {_fmt(ex['length_m'], ' m')}, final "
                 f"{_fmt([round(v, 3) for v in ex['final_position']] if ex['final_position'] else None)}")
    lines.extend(scene_lines(s.get("scene") or {}))
    rec = s.get("recording") or {}
    if rec:
        lines.append("  recording        : " + ("complete" if rec.get("complete") else
                                                 f"INCOMPLETE ({len(rec.get('problems', []))} problems, see notes)"))
    for n in s["notes"]:
        lines.append(f"  note: {n}")
    if s["plots"]:
        lines.append(f"  plots            : {', '.join(s['plots'])}")
    return "\n".join(lines)

