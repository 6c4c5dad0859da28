"""Kinematic-stability margins of a CDPR (paper §III): capacity γC (HSM) and dexterity γD.

Two wrench spaces
-----------------
``wrench_space="full"`` (the default): γC in the 6-D homogenized wrench space
``[fx, fy, fz, mx/r, my/r, mz/r]`` — the physically complete margin (the cables must also
hold roll and pitch). ``wrench_space="task"``: the rows ``TASK_ROWS`` = (fx, fy, fz, mz/r) of
the DoF the planner moves in yaw mode, the paper's 4-DOF setting (w_E = [0, 0, m_E g, 0],
Fig. 6). There the available wrench set is the projection of the 6-D zonotope onto those rows,
a 4-D zonotope whose generators are the same rows of W; HSM works on it directly (C(m, 3)
facet pairs). γD = 1/κ(Wᵀ) is always that of the full 6-D wrench matrix.

Raw and normalized
------------------
``capacity_raw`` [N] is the HSM signed distance of the worst task wrench to the boundary of the
available wrench set, in homogenized units (moments divided by r): the largest radius of a
ball of extra wrench, centred on the task wrench, that the cables can still balance (< 0:
distance by which the task wrench lies outside). ``capacity`` = raw / (2 r t_max), the paper's
normalization (§V-A). 2 r t_max is *not* an upper bound of the raw margin on a general layout
(γC = 1.00005 was measured at (1.89, 2.12, 2.30) on the default robot), and the normalized value
scales with r; use it to compare with the paper, the raw value for physical statements.

Layout
------
Every function here computes from a :class:`~cdpr_model.wrench_model.WrenchModel` alone (exit
points, anchors, r, tension bounds, task wrenches, frame box, pulleys), which
:class:`~cdpr_model.robot.RobotModel` builds (``robot.wrench_model``); they also accept the
robot itself (anything with a ``wrench_model``). This package never imports ``robot``.

:mod:`.reference` — the formulas (Gale-duality facet normals, one SVD per pose), also the home
of the kernels on W (:func:`hsm_capacity`, :func:`dexterity_of`, :func:`zonotope_facets`);
:mod:`.batched` — the same formulas with Cholesky algebra for well-conditioned poses, any m and
either wrench space; :mod:`.fast` — the same algebra specialized to 8 cables, full space, with W
from one matrix product (the numpy twin of the compiled kernel);
:mod:`.jit` — that kernel compiled with numba for any m ≥ 7, and its task-space sibling (used
when numba is installed, ``use_jit``). Every call goes through :func:`_evaluate`: for float64
pose arrays on a robot without pulleys, the compiled kernel (any m; without numba the numpy fast
kernel for m = 8), else the batched kernel on chunks of poses; then the reference kernel for the
poses they flag (γD < ``FAST_PATH_MIN_DEXTERITY``).

Narrowed tension band
---------------------
``tension_margin`` δ [N] (a number, or one per pose) also gives γC of the band
[t_min + δ, t_max − δ] from the same facet computation: a facet keeps its normal n and the
zonotope its centre, its support shrinks by δ Σ_j |y_j|, so γC_δ = min_k (s_k − δ Σ_j |y_j| / ‖n_k‖)
(``MarginSet.band_capacity_raw``; ``capacity_margin(..., tension_margin=δ)`` returns it). Equal,
to rounding, to γC of a robot whose bounds are narrowed by δ; 0 ≤ δ < (t_max − t_min)/2, else
CdprError ``BAD_TENSION_MARGIN``.
Errors: NaN/inf pose, bad quaternion, wrong shape, a position far outside the frame:
:class:`cdpr_model.errors.PoseError`; an anchor on its exit point:
:class:`cdpr_model.robot.SingularPoseError`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CdprError
from ..wrench_model import WrenchModel, WrenchModelSource, check_tension_margin, wrench_model_of
from . import jit as _jit
from .batched import FAST_PATH_MIN_DEXTERITY, batched_kernel, gram_dexterity
from .fast import FAST_CHUNK, consts as fast_consts, fast_kernel
from .reference import (CHUNK, FACET_TOLERANCE, GALE_MIN_DEXTERITY, RANK_TOLERANCE, KernelOut, dexterity_of,
                        facet_count, facet_table, hsm_capacity, reference_kernel, zonotope_facets)

Array = NDArray[np.float64]

#: Accepted values of ``wrench_space``.
WRENCH_SPACES = ("full", "task")
#: Rows of the homogenized wrench [fx, fy, fz, mx/r, my/r, mz/r] in the task space (yaw mode).
TASK_ROWS = (0, 1, 2, 5)
#: Use the compiled kernels (:mod:`.jit`) when numba is there (tests switch it off to compare
#: with the numpy kernels; ``CDPR_MARGINS_JIT=0`` disables it for a process).
use_jit = True
#: Poses per call of the fast kernel (name kept from the former module, where it was the
#: largest "small batch").
STACKED_BATCH = FAST_CHUNK


def _empty() -> Array:
    return np.empty(0)


#: The default ``tension_margin``: the full band (compared by identity first: the hot path skips
#: the check of the argument).
NO_MARGIN = 0.0


@dataclass(frozen=True)
class MarginSet:
    """Margins at N poses, all ``(N,)`` arrays.

    ``capacity``: γC / (2 r t_max) [-] (the paper's normalization; not a bound, see the module
    doc); ``capacity_raw``: γC [N] in the homogenized wrench space; ``dexterity``: γD = 1/κ(Wᵀ)
    in [0, 1] (6-D); ``global_index``: capacity + dexterity (eq. 17); ``wrench_feasible``:
    ``capacity_raw >= 0`` and the (task-space) W of full rank; ``wrench_space``: "full" or "task";
    ``band_capacity_raw``: γC [N] of the band [t_min + δ, t_max − δ] for the ``tension_margin``
    δ of the call (``capacity_raw`` itself when δ = 0 or not given).
    """

    capacity: Array
    capacity_raw: Array
    dexterity: Array
    global_index: Array
    wrench_feasible: NDArray[np.bool_]
    wrench_space: str = "full"
    band_capacity_raw: Array = field(default_factory=_empty, kw_only=True)

    def __post_init__(self) -> None:
        if not self.band_capacity_raw.size:                 # not given: the full band, δ = 0
            object.__setattr__(self, "band_capacity_raw", self.capacity_raw)

    def __len__(self) -> int:
        return int(self.capacity.shape[0])

    @property
    def band_feasible(self) -> NDArray[np.bool_]:
        """``band_capacity_raw >= 0`` and wrench-feasible: the task wrenches held within the band."""
        ok: NDArray[np.bool_] = (self.band_capacity_raw >= 0.0) & self.wrench_feasible
        return ok

    def __getitem__(self, index: Any) -> "MarginSet":
        """Sub-selection (slice, index array or mask); keeps 1-D arrays."""
        def pick(a: NDArray[Any]) -> NDArray[Any]:
            return np.atleast_1d(a[index])
        return MarginSet(pick(self.capacity), pick(self.capacity_raw), pick(self.dexterity),
                         pick(self.global_index), pick(self.wrench_feasible), self.wrench_space,
                         band_capacity_raw=pick(self.band_capacity_raw))


def task_rows(wrench_space: str) -> tuple[int, ...] | None:
    """Rows of W of a wrench space: None for "full"; raises CdprError(BAD_WRENCH_SPACE) otherwise."""
    if wrench_space == "full":
        return None
    if wrench_space == "task":
        return TASK_ROWS
    raise CdprError(f"wrench_space must be one of {', '.join(WRENCH_SPACES)}, got {wrench_space!r}",
                    code="BAD_WRENCH_SPACE")


def tension_margins(model: WrenchModel, tension_margin: ArrayLike, n: int) -> Array | None:
    """δ per pose ``(n,)`` from a number or ``n`` numbers, validated (0 ≤ δ < (t_max − t_min)/2,
    else CdprError ``BAD_TENSION_MARGIN``); None when every δ is 0 (no band to compute)."""
    if type(tension_margin) is float or type(tension_margin) is int:   # the common case, cheaply
        if tension_margin == 0:
            return None
        check_tension_margin(tension_margin, model.t_min, model.t_max)
        return np.full(n, float(tension_margin))
    try:
        arr = np.asarray(tension_margin, dtype=np.float64)
    except (TypeError, ValueError):
        raise CdprError(f"tension_margin must be a number or one number per pose [N], got {tension_margin!r}",
                        code="BAD_TENSION_MARGIN") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.shape != (n,):
        raise CdprError(f"tension_margin must be a number or one number per pose ({n}), got shape {arr.shape}",
                        code="BAD_TENSION_MARGIN")
    limit = 0.5 * (model.t_max - model.t_min)
    bad = ~((arr >= 0.0) & (arr < limit))                  # NaN fails both
    if bad.any():
        i = int(np.argmax(bad))
        raise CdprError(f"tension_margin must satisfy 0 <= delta < (t_max - t_min)/2 = {limit:g} N, "
                        f"got {float(arr[i])!r} (pose {i})", code="BAD_TENSION_MARGIN")
    return arr if arr.any() else None


def _evaluate(model: WrenchModel, poses: ArrayLike, wrench_space: str = "full",
              tension_margin: ArrayLike = NO_MARGIN) -> KernelOut:
    """γC_raw, the band's γC_raw (None without a δ), γD (6-D) and the rank-deficiency flags at ``poses``."""
    rows = task_rows(wrench_space)
    planar = model.dof_rows
    if planar is not None:                                # a planar robot: its DoF rows, either space
        return _evaluate_general(model, poses, planar, tension_margin, planar=True)
    if (model.pulleys is None and type(poses) is np.ndarray and poses.dtype == np.float64
            and poses.shape[-1:] == (7,) and poses.ndim <= 2):
        p = poses.reshape(-1, 7)
        delta = None if tension_margin is NO_MARGIN else tension_margins(model, tension_margin, p.shape[0])
        got = (_evaluate_fast(model, p, delta) if rows is None
               else _evaluate_task_fast(model, p, rows, delta))
        if got is not None:
            return got
    return _evaluate_general(model, poses, rows, tension_margin)


def _tasks_of(model: WrenchModel, p: Array) -> Array | None:
    """The per-pose task wrenches ``(n, k, 6)`` of unvalidated poses when the task turns with the
    platform (None: pose-independent, or the poses are malformed: the general path raises)."""
    if not model.pose_dependent_task:
        return None
    with np.errstate(all="ignore"):
        try:
            return model.task_wrenches_at(p)[0]
        except CdprError:
            return None


def _evaluate_task_fast(model: WrenchModel, p: Array, rows: tuple[int, ...], delta: Array | None
                        ) -> KernelOut | None:
    """The task-space γC by the compiled kernel (4-D facet normals directly), the reference kernel
    for the poses it flags, as :func:`_evaluate_general` does; None: use the general path (no
    numba, ``use_jit`` off, an unusual pose)."""
    n = p.shape[0]
    if n == 0 or not (_jit.AVAILABLE and use_jit):
        return None
    task = _tasks_of(model, p)
    if model.pose_dependent_task and task is None:
        return None
    got = _jit.jit_task_kernel(model, fast_consts(model), p, rows, task, delta)
    if got is None:
        return None
    raw, band, dex, redo = got
    flat = np.zeros(n, dtype=bool)
    if redo.any():
        idx = np.flatnonzero(redo)
        q = model.checked_poses(p[idx])
        W = model.wrench_matrix(q)
        tk, per_pose = model.task_wrenches_at(q)
        tk = (tk if per_pose else np.broadcast_to(tk[None], (idx.size,) + tk.shape))[..., rows]
        r_raw, r_band, _, r_flat = reference_kernel(W[:, rows, :], tk, model.t_min, model.t_max,
                                                    None if delta is None else delta[idx])
        raw[idx], flat[idx] = r_raw, r_flat
        if band is not None and r_band is not None:
            band[idx] = r_band
        dex[idx] = dexterity_of(W)                      # γD stays that of the 6-D W
    return raw, band, dex, flat


def _evaluate_fast(model: WrenchModel, p: Array, delta: Array | None) -> KernelOut | None:
    """The compiled kernel (any m) or the numpy fast kernel (m = 8) chunk by chunk, the reference
    kernel for the poses it flags; None: use the general path."""
    n = p.shape[0]
    if n == 0:
        return None
    if _jit.AVAILABLE and use_jit:
        task = None
        if model.pose_dependent_task:
            task = _tasks_of(model, p)
            if task is None:
                return None
        got = _jit.jit_kernel(model, fast_consts(model), p, task, delta)
        if got is None:
            return None
        raw, band, dex, redo = got
    elif model.num_cables != 8:
        return None
    elif n <= FAST_CHUNK:
        with np.errstate(all="ignore"):                   # unusual poses give None; flagged ones are redone
            got = fast_kernel(model, p, delta)
        if got is None:
            return None
        raw, band, dex, redo = got
    else:
        raw, dex, redo = np.empty(n), np.empty(n), np.empty(n, dtype=bool)
        band = None if delta is None else np.empty(n)
        with np.errstate(all="ignore"):
            for lo in range(0, n, FAST_CHUNK):
                hi = lo + FAST_CHUNK
                got = fast_kernel(model, p[lo:hi], None if delta is None else delta[lo:hi])
                if got is None:
                    return None
                raw[lo:hi], dex[lo:hi], redo[lo:hi] = got[0], got[2], got[3]
                if band is not None and got[1] is not None:
                    band[lo:hi] = got[1]
    flat = np.zeros(n, dtype=bool)
    if redo.any():
        idx = np.flatnonzero(redo)
        q = model.checked_poses(p[idx])
        task, per_pose = model.task_wrenches_at(q)
        tk = task if per_pose else np.broadcast_to(task[None], (idx.size,) + task.shape)
        r_raw, r_band, r_dex, r_flat = reference_kernel(model.wrench_matrix(q), tk, model.t_min, model.t_max,
                                                        None if delta is None else delta[idx])
        raw[idx], dex[idx], flat[idx] = r_raw, r_dex, r_flat
        if band is not None and r_band is not None:
            band[idx] = r_band
    return raw, band, dex, flat


def _evaluate_general(model: WrenchModel, poses: ArrayLike, rows: tuple[int, ...] | None,
                      tension_margin: ArrayLike = 0.0, *, planar: bool = False) -> KernelOut:
    """Any model and wrench space: the batched kernel on chunks, the reference kernel for flagged
    poses. ``planar``: ``rows`` are a planar robot's DoF rows, and γD is that of those rows too."""
    p = model.checked_poses(poses)
    n = p.shape[0]
    delta = tension_margins(model, tension_margin, n)
    tab = facet_table(model.num_cables, 6 if rows is None else len(rows))
    t_min, t_max = model.t_min, model.t_max
    task, per_pose = model.task_wrenches_at(p)
    raw, dex, flat = np.empty(n), np.empty(n), np.zeros(n, dtype=bool)
    band = None if delta is None else np.empty(n)
    for lo in range(0, n, CHUNK):
        hi = min(lo + CHUNK, n)
        W = model.wrench_matrix(p[lo:hi])
        tk = task[lo:hi] if per_pose else np.broadcast_to(task[None], (hi - lo,) + task.shape)
        Ws = W if rows is None else W[:, rows, :]
        if rows is not None:
            tk = tk[..., rows]
        dl = None if delta is None else delta[lo:hi]
        with np.errstate(all="ignore"):                   # flagged poses are redone below
            r_c, b_c, d_c, redo = batched_kernel(Ws, tk, t_min, t_max, tab, dl)
            if rows is not None and not planar:           # γD stays that of the 6-D W
                d_c = gram_dexterity(W @ W.transpose(0, 2, 1))
        if rows is not None and not planar:
            low = ~(d_c >= FAST_PATH_MIN_DEXTERITY)
            if low.any():
                d_c[low] = dexterity_of(W[low])
        if redo.any():
            idx = np.flatnonzero(redo)
            f_raw, f_band, f_dex, f_flat = reference_kernel(Ws[idx], tk[idx], t_min, t_max,
                                                            None if dl is None else dl[idx])
            r_c[idx], flat[lo + idx] = f_raw, f_flat
            if b_c is not None and f_band is not None:
                b_c[idx] = f_band
            if rows is None or planar:
                d_c[idx] = f_dex
        raw[lo:hi], dex[lo:hi] = r_c, d_c
        if band is not None and b_c is not None:
            band[lo:hi] = b_c
    return raw, band, dex, flat


def capacity_margin(source: WrenchModelSource, poses: ArrayLike, normalized: bool = True,
                    wrench_space: str = "full", *, tension_margin: ArrayLike = 0.0) -> Array:
    """γC at poses ``(7,)``/``(N, 7)`` → ``(N,)``: normalized by 2 r t_max, or raw [N]; with
    ``tension_margin`` δ, γC of the band [t_min + δ, t_max − δ] (same normalization)."""
    model = wrench_model_of(source)
    raw, band, _, _ = _evaluate(model, poses, wrench_space, tension_margin)
    if band is not None:
        raw = band
    return raw / model.capacity_normalization if normalized else raw


def dexterity_margin(source: WrenchModelSource, poses: ArrayLike) -> Array:
    """γD = 1/κ(J), J = Wᵀ (homogenized, 6-D; a planar robot: its DoF rows) at poses
    ``(7,)``/``(N, 7)`` → ``(N,)`` in [0, 1]."""
    model = wrench_model_of(source)
    p = model.checked_poses(poses)
    rows = model.dof_rows
    out = np.empty(p.shape[0])
    for lo in range(0, p.shape[0], CHUNK):
        W = model.wrench_matrix(p[lo:lo + CHUNK])
        out[lo:lo + CHUNK] = dexterity_of(W if rows is None else W[:, rows, :])
    return out


def margins(source: WrenchModelSource, poses: ArrayLike, wrench_space: str = "full", *,
            tension_margin: ArrayLike = NO_MARGIN) -> MarginSet:
    """γC (normalized and raw), γD, γ = γC + γD and wrench feasibility at once; with
    ``tension_margin`` δ [N] (a number or one per pose) also γC of the band [t_min + δ, t_max − δ]
    (``band_capacity_raw``) from the same facets."""
    model = source if type(source) is WrenchModel else wrench_model_of(source)
    raw, band, dex, flat = _evaluate(model, poses, wrench_space, tension_margin)
    cap = raw / model.capacity_normalization
    return MarginSet(cap, raw, dex, cap + dex, (raw >= 0.0) & ~flat, wrench_space,
                     band_capacity_raw=raw if band is None else band)


__all__ = ["MarginSet", "capacity_margin", "dexterity_margin", "margins", "hsm_capacity", "dexterity_of",
           "zonotope_facets", "facet_count", "task_rows", "tension_margins", "WRENCH_SPACES", "TASK_ROWS",
           "RANK_TOLERANCE", "FACET_TOLERANCE", "GALE_MIN_DEXTERITY", "FAST_PATH_MIN_DEXTERITY", "STACKED_BATCH",
           "WrenchModel", "NO_MARGIN"]
