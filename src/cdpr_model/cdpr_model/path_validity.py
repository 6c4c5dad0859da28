"""Is a path still valid in a scene? Poses or a cable-length trajectory (docs/collision.md#path-validity).

:func:`check_path` checks, in order along the path: each pose (platform centre inside the frame,
collision-free by :meth:`Scene.state_valid`, capacity margin γC ≥ the threshold), then each motion
between consecutive poses (the planner's swept checks, :meth:`Scene.motion_valid_batch`, and γC at
samples ``edge_resolution`` apart in the planner's pose metric). It stops at the first invalid
pose or motion and says which, where (index, platform-centre arc length, time) and why (the
colliding pair). Work goes in chunks from ``start_index`` with the compiled checks, so a
trajectory that fails early costs little.

:func:`poses_from_lengths` turns a cable-length trajectory (``trajectory_msgs/JointTrajectory``)
into poses by forward kinematics. For "is the remaining trajectory still valid after this scene
change", check the remaining poses against ``scene.subset(changed_ids)`` (only what the change
added or moved can make a path that was valid invalid) with ``capacity_threshold=None``:
:func:`remaining_valid`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import geometry as geo
from .kinematics import forward_kinematics, ordered_lengths
from .poses import as_pose_batch
from .rotations import relative_rotation, rotate_quaternions
from .scene import Scene

Array = NDArray[np.float64]
MarginFn = Callable[[Array], Any]

#: Poses (and the motions starting at them) per chunk of work.
CHUNK = 256
#: Samples along an invalid motion when looking for the pair that collides (and where).
CONTACT_SAMPLES = 64


@dataclass(frozen=True)
class PathValidity:
    """The outcome of :func:`check_path`.

    ``first_invalid_index``: the first invalid pose, or the start pose of the first invalid
    motion (0 when valid); ``first_invalid_arc_length`` [m]: platform-centre arc length from
    the first pose checked to that pose. ``kind``: ``""``, ``"frame"``, ``"collision"`` or
    ``"capacity"``; ``at``: ``"pose"`` or ``"motion"``; ``pair``: the colliding pair
    (``cable_3/box_07``) when known. ``contact_arc_length`` [m]: along an invalid motion, the
    arc length of the first sample found invalid (the motion's start when none is: the swept
    check is conservative by up to ``motion_tolerance``); ``first_invalid_time`` [s]: the same
    instant when the caller gave times (NaN otherwise). ``poses_checked`` / ``motions_checked``
    count the work done.
    """

    valid: bool
    first_invalid_index: int = 0
    first_invalid_arc_length: float = 0.0
    reason: str = ""
    kind: str = ""
    at: str = ""
    pair: str = ""
    contact_arc_length: float = 0.0
    first_invalid_time: float = math.nan
    poses_checked: int = 0
    motions_checked: int = 0


def poses_from_lengths(scene: Scene, joint_names: Sequence[str], positions: ArrayLike,
                       initial_pose: ArrayLike) -> Array:
    """Poses ``(T, 7)`` of a cable-length trajectory (columns ``joint_names``, any order of
    ``cable_1..cable_m``) by forward kinematics from ``initial_pose`` (e.g. the platform's
    current pose). Raises :class:`~cdpr_model.errors.CdprError` (``BAD_TRAJECTORY``: names,
    shape, NaN, lengths <= 0; ``FK_FAILED``: lengths no pose has)."""
    return forward_kinematics(scene.robot, ordered_lengths(scene.robot, joint_names, positions), initial_pose)


def check_path(scene: Scene, poses: ArrayLike, *, capacity_threshold: float | None = 0.0,
               margin_fn: MarginFn | None = None, wrench_space: str = "full", edge_resolution: float = 0.01,
               angle_weight: float = 0.25, start_index: int = 0, times: ArrayLike | None = None,
               chunk: int = CHUNK, pose_mask: NDArray[np.bool_] | None = None,
               motion_mask: NDArray[np.bool_] | None = None) -> PathValidity:
    """Check ``poses (N, 7)`` from ``start_index`` on (see the module doc).

    ``capacity_threshold``: normalized γC every pose and motion sample must reach (None: no
    margin check); ``margin_fn(poses) -> obj.capacity`` (default ``robot.margins`` in
    ``wrench_space``); ``edge_resolution`` [m] / ``angle_weight`` [m/rad]: the γC samples along
    motions, as the planner's (``ValidityModel``); ``times (N,)`` [s] to get the time of the
    first invalid instant. ``pose_mask (N,)`` / ``motion_mask (N - 1,)``: check only these poses
    and motions (the others count as valid; :func:`remaining_valid`'s broad phase). Raises
    :class:`~cdpr_model.errors.PoseError` for malformed poses.
    """
    p = as_pose_batch(poses)
    n = p.shape[0]
    t = None if times is None else np.asarray(times, dtype=np.float64).reshape(-1)
    if t is not None and t.shape[0] != n:
        raise ValueError(f"check_path: {t.shape[0]} times for {n} poses")
    s0 = int(start_index)
    if not 0 <= s0 < max(n, 1):
        raise ValueError(f"check_path: start_index {start_index} outside [0, {n})")
    robot = scene.robot
    margins: MarginFn = margin_fn if margin_fn is not None else (
        lambda q: robot.margins(q, wrench_space=wrench_space))
    seg = np.zeros(n)
    seg[1:] = np.linalg.norm(np.diff(p[:, :3], axis=0), axis=1)
    cum = np.cumsum(seg)
    arc = cum - cum[s0] if n else cum
    thr = None if capacity_threshold is None else float(capacity_threshold)
    done_p = done_m = 0
    for s in range(s0, n, max(int(chunk), 1)):
        e = min(s + chunk, n)
        sel = np.arange(s, e) if pose_mask is None else s + np.flatnonzero(pose_mask[s:e])
        bad_pose = _first_bad_pose(scene, p[sel], thr, margins) if sel.size else None
        if bad_pose is not None:
            bad_pose = (int(sel[bad_pose[0]]) - s, *bad_pose[1:])
        done_p += sel.size
        m_end = min(e, n - 1)                                  # motions s -> s+1, ..., m_end-1 -> m_end
        bad_motion = None
        msel = np.arange(s, m_end) if motion_mask is None else s + np.flatnonzero(motion_mask[s:m_end])
        if bad_pose is not None:
            msel = msel[msel < s + bad_pose[0]]                # a motion after the failed pose does not matter
        if msel.size:
            bad_motion = _first_bad_motion(scene, p[msel], p[msel + 1], thr, margins, edge_resolution, angle_weight,
                                           msel)
            if bad_motion is not None:
                bad_motion = (int(msel[bad_motion[0]]) - s, *bad_motion[1:])
            done_m += msel.size
        if bad_pose is None and bad_motion is None:
            continue
        if bad_pose is not None and (bad_motion is None or bad_pose[0] <= bad_motion[0]):
            i, kind, describe = bad_pose
            reason, pair = describe()
            k = s + i
            return PathValidity(False, k, float(arc[k]), reason, kind, "pose", pair, float(arc[k]),
                                math.nan if t is None else float(t[k]), done_p, done_m)
        assert bad_motion is not None
        i, kind, reason, pair, frac = bad_motion
        k = s + i
        contact = float(arc[k] + frac * seg[k + 1])
        when = math.nan if t is None else float(t[k] + frac * (t[k + 1] - t[k]))
        return PathValidity(False, k, float(arc[k]), reason, kind, "motion", pair, contact, when, done_p, done_m)
    return PathValidity(True, poses_checked=done_p, motions_checked=done_m)


def remaining_valid(scene: Scene, poses: ArrayLike, changed_ids: Iterable[str], *, start_index: int = 0,
                    times: ArrayLike | None = None) -> PathValidity:
    """After a scene change: is the rest of a path that was valid before still valid? Checks
    ``poses[start_index:]`` against only the obstacles ``changed_ids`` (added or moved) of the new
    ``scene``: the rest of the scene did not change, and γC does not depend on obstacles."""
    ids = list(changed_ids)
    p = as_pose_batch(poses)
    if not ids:
        return PathValidity(True)
    sub = scene.subset(ids)
    s0 = int(start_index)
    near_pose = np.zeros(p.shape[0], dtype=bool)
    near_motion = np.zeros(max(p.shape[0] - 1, 0), dtype=bool)
    if 0 <= s0 < p.shape[0]:                       # (check_path refuses a bad start_index)
        near_pose[s0:], near_motion[s0:] = _may_touch(sub, p[s0:])
    return check_path(sub, p, capacity_threshold=None, start_index=start_index, times=times,
                      pose_mask=near_pose, motion_mask=near_motion)


def _may_touch(scene: Scene, p: Array) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Poses ``(N,)`` and motions ``(N - 1,)`` that may come within the thresholds (plus
    2 ``motion_tolerance`` + 1 mm) of an obstacle body of ``scene``: a conservative broad phase
    on bounding spheres. Along a motion every cable point stays within L_i = |Δp| + θ |b_i| of
    the cable at its start (its anchor moves at most that far, the exit point not at all) and
    every platform point within |Δp| + θ ρ_p of where it was; so a body whose sphere is farther
    than that plus the threshold cannot be reached. Exit pulleys: everything may touch."""
    g = scene.model
    n = p.shape[0]
    if g.robot.pulleys is not None or g.K == 0 or n == 0:
        every = g.K > 0 or g.robot.pulleys is not None
        return np.full(n, every), np.full(max(n - 1, 0), every)
    margin = 2.0 * g.motion_tolerance + 1e-3
    rot, B = g.anchors(p)
    # (N, m, K) cable lower bounds and (N, K) platform lower bounds at the poses
    lb_c = (geo.point_segment_distance(g.oc[None, None], g.A[None, :, None], B[:, :, None]) - g.orad - g.r
            - g.safety_clearance - margin)
    lb_p = np.linalg.norm(g.oc[None] - p[:, None, :3], axis=2) - g.orad - g.rho_p - g.safety_clearance - margin
    near_pose = (lb_c.min(axis=(1, 2)) < 0) | (lb_p.min(axis=1) < 0)
    if n < 2:
        return near_pose, np.zeros(0, dtype=bool)
    angle, _ = relative_rotation(p[:-1, 3:], p[1:, 3:])
    dp = np.linalg.norm(p[1:, :3] - p[:-1, :3], axis=1)
    L = dp[:, None] + angle[:, None] * g.rho_b[None]                          # (N-1, m)
    reach_c = (lb_c[:-1] - L[:, :, None]).min(axis=(1, 2))
    reach_p = (lb_p[:-1] - (dp + angle * g.rho_p)[:, None]).min(axis=1)
    return near_pose, (reach_c < 0) | (reach_p < 0)


# ============================================================================ pieces
def _first_bad_pose(scene: Scene, block: Array, thr: float | None,
                    margins: MarginFn) -> tuple[int, str, Callable[[], tuple[str, str]]] | None:
    """(index in block, kind, describe) of the first invalid pose, or None; ``describe()`` gives
    (reason, pair) — called only for the failure that is reported (naming the pair costs GJK calls)."""
    robot = scene.robot
    n = block.shape[0]
    inside = robot.inside_frame(block)
    free = scene.state_valid(block)
    first = {"frame": _first_false(inside), "collision": _first_false(free)}
    cap: Array | None = None
    if thr is not None:
        cap = np.asarray(margins(block).capacity, dtype=np.float64).reshape(n)
        first["capacity"] = _first_false(cap >= thr)
    kind = min((k for k in first if first[k] is not None), key=lambda k: (first[k], list(first).index(k)),
               default=None)
    if kind is None:
        return None
    i = first[kind]
    assert i is not None
    pose = block[i].copy()
    if kind == "frame":
        lo, hi = robot.frame_min, robot.frame_max
        text = (f"outside the frame: platform centre {np.round(pose[:3], 4).tolist()} not in "
                f"{np.round(lo, 4).tolist()} .. {np.round(hi, 4).tolist()}")
        return i, kind, lambda: (text, "")
    if kind == "collision":
        def collision() -> tuple[str, str]:
            pair, labels = _pairs_at(scene, pose)
            return (f"collision {labels}" if labels else "collision (state check)"), pair
        return i, kind, collision
    assert cap is not None and thr is not None
    text = f"capacity {cap[i]:.4g} < {thr:.4g}"
    return i, kind, lambda: (text, "")


def _first_bad_motion(scene: Scene, a: Array, b: Array, thr: float | None, margins: MarginFn,
                      edge_resolution: float, angle_weight: float,
                      index: NDArray[np.int64] | None = None) -> tuple[int, str, str, str, float] | None:
    """(index, kind, reason, pair, fraction) of the first invalid motion ``a[j] -> b[j]``, or None."""
    if a.shape[0] == 0:
        return None
    ok = scene.motion_valid_batch(a, b)
    j_col = _first_false(ok)
    j_cap: int | None = None
    cap_info: tuple[float, float] | None = None
    if thr is not None:
        got = _first_low_capacity(a[:j_col] if j_col is not None else a, b[:j_col] if j_col is not None else b,
                                  thr, margins, edge_resolution, angle_weight)
        if got is not None:
            j_cap, frac_c, value = got
            cap_info = (frac_c, value)
    if j_col is None and j_cap is None:
        return None
    if j_cap is not None and (j_col is None or j_cap < j_col):
        assert cap_info is not None and thr is not None
        k = j_cap if index is None else int(index[j_cap])          # the path's own pose numbers in the text
        return (j_cap, "capacity", f"capacity {cap_info[1]:.4g} < {thr:.4g} along the motion {k} -> {k + 1}",
                "", cap_info[0])
    assert j_col is not None
    k = j_col if index is None else int(index[j_col])
    frac, pair, labels = _contact(scene, a[j_col], b[j_col])
    if labels:
        reason = f"collision {labels} along the motion {k} -> {k + 1}"
    else:
        reason = (f"collision along the motion {k} -> {k + 1} (swept check: no sampled pose collides, "
                  f"a pair comes within motion_tolerance {scene.motion_tolerance:g} m of its threshold)")
    return j_col, "collision", reason, pair, frac


def _first_low_capacity(a: Array, b: Array, thr: float, margins: MarginFn, edge_resolution: float,
                        angle_weight: float) -> tuple[int, float, float] | None:
    """(motion, fraction, γC) of the first sample strictly inside a motion with γC < thr."""
    if a.shape[0] == 0:
        return None
    angle, axis = relative_rotation(a[:, 3:], b[:, 3:])
    length = np.linalg.norm(b[:, :3] - a[:, :3], axis=1) + angle_weight * angle
    nseg = np.maximum(1, np.ceil(length / edge_resolution - 1e-12)).astype(np.int64)
    inner = nseg - 1
    if int(inner.sum()) == 0:
        return None
    owner = np.repeat(np.arange(a.shape[0]), inner)
    k = np.arange(owner.size) - np.repeat(np.cumsum(inner) - inner, inner) + 1
    frac = k / nseg[owner]
    pos = a[owner, :3] + frac[:, None] * (b[owner, :3] - a[owner, :3])
    quat = rotate_quaternions(a[owner, 3:], axis[owner], angle[owner] * frac)
    cap = np.asarray(margins(np.concatenate([pos, quat], axis=1)).capacity, dtype=np.float64).reshape(-1)
    low = _first_false(cap >= thr)
    if low is None:
        return None
    return int(owner[low]), float(frac[low]), float(cap[low])


def _contact(scene: Scene, a: Array, b: Array) -> tuple[float, str, str]:
    """(fraction, first pair, all pairs) at the first colliding sample of the motion ``a -> b``
    (0, "", "" when no sample collides)."""
    ts = np.linspace(0.0, 1.0, CONTACT_SAMPLES + 1)
    angle, axis = relative_rotation(a[None, 3:], b[None, 3:])
    pos = a[:3] + ts[:, None] * (b[:3] - a[:3])
    quat = rotate_quaternions(np.broadcast_to(a[3:], (ts.size, 4)), np.broadcast_to(axis, (ts.size, 3)),
                              angle[0] * ts)
    samples = np.concatenate([pos, quat], axis=1)
    j = _first_false(scene.state_valid(samples))
    if j is None:
        return 0.0, "", ""
    pair, labels = _pairs_at(scene, samples[j])
    return float(ts[j]), pair, labels


def _pairs_at(scene: Scene, pose: Array) -> tuple[str, str]:
    hits = sorted(scene.collisions(pose), key=lambda h: h.distance)
    return (hits[0].label if hits else ""), ", ".join(h.label for h in hits[:4])


def _first_false(ok: NDArray[np.bool_]) -> int | None:
    bad = np.flatnonzero(~np.asarray(ok, dtype=bool))
    return int(bad[0]) if bad.size else None
