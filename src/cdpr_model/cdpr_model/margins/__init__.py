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
:mod:`.reference` — the formulas (Gale-duality facet normals, one SVD per pose), also the home
of the kernels on W (:func:`hsm_capacity`, :func:`dexterity_of`, :func:`zonotope_facets`);
:mod:`.batched` — the same formulas with Cholesky algebra for well-conditioned poses, any m and
either wrench space; :mod:`.fast` — the same algebra specialized to the common case (8 cables,
full space: the default robot, the planner's calls), with W from one matrix product;
:mod:`.jit` — that kernel compiled with numba (used when numba is installed, ``use_jit``). Every call
goes through :func:`_evaluate`: the fast or the batched kernel on chunks of poses, then the
reference kernel for the poses they flag (γD < ``FAST_PATH_MIN_DEXTERITY``).
Errors: NaN/inf pose, bad quaternion, wrong shape, a position far outside the frame:
:class:`cdpr_model.errors.PoseError`; an anchor on its exit point:
:class:`cdpr_model.robot.SingularPoseError`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CdprError
from .batched import FAST_PATH_MIN_DEXTERITY, batched_kernel, gram_dexterity
from . import jit as _jit
from .fast import FAST_CHUNK, consts as fast_consts, fast_kernel
from .reference import (CHUNK, FACET_TOLERANCE, GALE_MIN_DEXTERITY, RANK_TOLERANCE, dexterity_of, facet_count,
                        facet_table, hsm_capacity, reference_kernel, zonotope_facets)

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import RobotModel

#: Accepted values of ``wrench_space``.
WRENCH_SPACES = ("full", "task")
#: Rows of the homogenized wrench [fx, fy, fz, mx/r, my/r, mz/r] in the task space (yaw mode).
TASK_ROWS = (0, 1, 2, 5)
#: Use the compiled kernel (:mod:`.jit`) for the fast case when numba is there (tests switch it
#: off to compare with the numpy kernel; ``CDPR_MARGINS_JIT=0`` disables it for a process).
use_jit = True
#: Poses per call of the fast kernel (name kept from the former module, where it was the
#: largest "small batch").
STACKED_BATCH = FAST_CHUNK


@dataclass(frozen=True)
class MarginSet:
    """Margins at N poses, all ``(N,)`` arrays.

    ``capacity``: γC / (2 r t_max) [-] (the paper's normalization; not a bound, see the module
    doc); ``capacity_raw``: γC [N] in the homogenized wrench space; ``dexterity``: γD = 1/κ(Wᵀ)
    in [0, 1] (6-D); ``global_index``: capacity + dexterity (eq. 17); ``wrench_feasible``:
    ``capacity_raw >= 0`` and the (task-space) W of full rank; ``wrench_space``: "full" or "task".
    """

    capacity: NDArray[np.float64]
    capacity_raw: NDArray[np.float64]
    dexterity: NDArray[np.float64]
    global_index: NDArray[np.float64]
    wrench_feasible: NDArray[np.bool_]
    wrench_space: str = "full"

    def __len__(self) -> int:
        return int(self.capacity.shape[0])

    def __getitem__(self, index) -> "MarginSet":
        """Sub-selection (slice, index array or mask); keeps 1-D arrays."""
        def pick(a: NDArray) -> NDArray:
            return np.atleast_1d(a[index])
        return MarginSet(pick(self.capacity), pick(self.capacity_raw), pick(self.dexterity),
                         pick(self.global_index), pick(self.wrench_feasible), self.wrench_space)


def task_rows(wrench_space: str) -> tuple[int, ...] | None:
    """Rows of W of a wrench space: None for "full"; raises CdprError(BAD_WRENCH_SPACE) otherwise."""
    if wrench_space == "full":
        return None
    if wrench_space == "task":
        return TASK_ROWS
    raise CdprError(f"wrench_space must be one of {', '.join(WRENCH_SPACES)}, got {wrench_space!r}",
                    code="BAD_WRENCH_SPACE")


def _evaluate(robot: "RobotModel", poses: ArrayLike, wrench_space: str = "full"
              ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """γC_raw, γD (6-D) and the rank-deficiency flags at ``poses``."""
    rows = task_rows(wrench_space)
    if (robot.num_cables == 8 and robot.pulleys is None and type(poses) is np.ndarray and poses.dtype == np.float64
            and poses.shape[-1:] == (7,) and poses.ndim <= 2):
        got = (_evaluate_fast(robot, poses.reshape(-1, 7)) if rows is None
               else _evaluate_task_fast(robot, poses.reshape(-1, 7), rows))
        if got is not None:
            return got
    return _evaluate_general(robot, poses, rows)


def _evaluate_task_fast(robot: "RobotModel", p: NDArray[np.float64], rows: tuple[int, ...]
                        ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]] | None:
    """The task-space γC by the compiled kernel (4-D facet normals directly), the reference kernel
    for the poses it flags, as :func:`_evaluate_general` does; None: use the general path (no
    numba, ``use_jit`` off, a pose-dependent task, an unusual pose)."""
    n = p.shape[0]
    if n == 0 or not (_jit.AVAILABLE and use_jit) or robot._pose_dependent_task:  # type: ignore[attr-defined]
        return None
    got = _jit.jit_task_kernel(robot, fast_consts(robot), p, rows)
    if got is None:
        return None
    raw, dex, redo = got
    flat = np.zeros(n, dtype=bool)
    if redo.any():
        idx = np.flatnonzero(redo)
        q = robot.checked_poses(p[idx])
        W = robot._wrench_matrix(q)
        task, _ = robot.homogenized_task_wrenches_at(q)
        tk = np.broadcast_to(task[None], (idx.size,) + task.shape)[..., rows]
        raw[idx], _, flat[idx] = reference_kernel(W[:, rows, :], tk, robot.t_min, robot.t_max)
        dex[idx] = dexterity_of(W)                      # γD stays that of the 6-D W
    return raw, dex, flat


def _evaluate_fast(robot: "RobotModel", p: NDArray[np.float64]
                   ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]] | None:
    """The fast kernel chunk by chunk, the reference kernel for the poses it flags; None: use the general path."""
    n = p.shape[0]
    if n == 0:
        return None
    if _jit.AVAILABLE and use_jit and not robot._pose_dependent_task:  # type: ignore[attr-defined]
        got = _jit.jit_kernel(robot, fast_consts(robot), p)
        if got is None:
            return None
        raw, dex, redo = got
    elif n <= FAST_CHUNK:
        with np.errstate(all="ignore"):                   # unusual poses give None; flagged ones are redone
            got = fast_kernel(robot, p)
        if got is None:
            return None
        raw, dex, redo = got
    else:
        raw, dex, redo = np.empty(n), np.empty(n), np.empty(n, dtype=bool)
        with np.errstate(all="ignore"):
            for lo in range(0, n, FAST_CHUNK):
                got = fast_kernel(robot, p[lo:lo + FAST_CHUNK])
                if got is None:
                    return None
                raw[lo:lo + FAST_CHUNK], dex[lo:lo + FAST_CHUNK], redo[lo:lo + FAST_CHUNK] = got
    flat = np.zeros(n, dtype=bool)
    if redo.any():
        idx = np.flatnonzero(redo)
        q = robot.checked_poses(p[idx])
        task, per_pose = robot.homogenized_task_wrenches_at(q)
        tk = task if per_pose else np.broadcast_to(task[None], (idx.size,) + task.shape)
        raw[idx], dex[idx], flat[idx] = reference_kernel(robot._wrench_matrix(q), tk, robot.t_min, robot.t_max)
    return raw, dex, flat


def _evaluate_general(robot: "RobotModel", poses: ArrayLike, rows: tuple[int, ...] | None
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Any robot and wrench space: the batched kernel on chunks, the reference kernel for flagged poses."""
    p = robot.checked_poses(poses)
    n, m = p.shape[0], robot.num_cables
    tab = facet_table(m, 6 if rows is None else len(rows))
    t_min, t_max = robot.t_min, robot.t_max
    task, per_pose = robot.homogenized_task_wrenches_at(p)
    raw, dex, flat = np.empty(n), np.empty(n), np.zeros(n, dtype=bool)
    for lo in range(0, n, CHUNK):
        hi = min(lo + CHUNK, n)
        W = robot._wrench_matrix(p[lo:hi])
        tk = task[lo:hi] if per_pose else np.broadcast_to(task[None], (hi - lo,) + task.shape)
        Ws = W if rows is None else W[:, rows, :]
        if rows is not None:
            tk = tk[..., rows]
        with np.errstate(all="ignore"):                   # flagged poses are redone below
            r_c, d_c, redo = batched_kernel(Ws, tk, t_min, t_max, tab)
            if rows is not None:                          # γD stays that of the 6-D W
                d_c = gram_dexterity(W @ W.transpose(0, 2, 1))
        if rows is not None:
            low = ~(d_c >= FAST_PATH_MIN_DEXTERITY)
            if low.any():
                d_c[low] = dexterity_of(W[low])
        if redo.any():
            idx = np.flatnonzero(redo)
            r_c[idx], d_ref, flat[lo + idx] = reference_kernel(Ws[idx], tk[idx], t_min, t_max)
            if rows is None:
                d_c[idx] = d_ref
        raw[lo:hi], dex[lo:hi] = r_c, d_c
    return raw, dex, flat


def capacity_margin(robot: "RobotModel", poses: ArrayLike, normalized: bool = True,
                    wrench_space: str = "full") -> NDArray[np.float64]:
    """γC at poses ``(7,)``/``(N, 7)`` → ``(N,)``: normalized by 2 r t_max, or raw [N]."""
    raw, _, _ = _evaluate(robot, poses, wrench_space)
    return raw / robot.capacity_normalization if normalized else raw


def dexterity_margin(robot: "RobotModel", poses: ArrayLike) -> NDArray[np.float64]:
    """γD = 1/κ(J), J = Wᵀ (homogenized, 6-D) at poses ``(7,)``/``(N, 7)`` → ``(N,)`` in [0, 1]."""
    p = robot.checked_poses(poses)
    out = np.empty(p.shape[0])
    for lo in range(0, p.shape[0], CHUNK):
        out[lo:lo + CHUNK] = dexterity_of(robot._wrench_matrix(p[lo:lo + CHUNK]))
    return out


def margins(robot: "RobotModel", poses: ArrayLike, wrench_space: str = "full") -> MarginSet:
    """γC (normalized and raw), γD, γ = γC + γD and wrench feasibility at once."""
    raw, dex, flat = _evaluate(robot, poses, wrench_space)
    cap = raw / robot.capacity_normalization
    return MarginSet(capacity=cap, capacity_raw=raw, dexterity=dex, global_index=cap + dex,
                     wrench_feasible=(raw >= 0.0) & ~flat, wrench_space=wrench_space)


__all__ = ["MarginSet", "capacity_margin", "dexterity_margin", "margins", "hsm_capacity", "dexterity_of",
           "zonotope_facets", "facet_count", "task_rows", "WRENCH_SPACES", "TASK_ROWS", "RANK_TOLERANCE",
           "FACET_TOLERANCE", "GALE_MIN_DEXTERITY", "FAST_PATH_MIN_DEXTERITY", "STACKED_BATCH"]
