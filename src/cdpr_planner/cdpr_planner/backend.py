"""The ONE numba/numpy switch of cdpr_planner: which implementation runs the search's bookkeeping.

Two implementations of the same small set of operations (:class:`Backend`):

* :class:`NumpyBackend` — vectorized numpy; the oracle (``tests/unit/planner/test_backend.py``
  pins the other to it to 1e-12, and a seeded plan grows the same tree with either);
* :class:`NumbaBackend` — the compiled loops of :mod:`cdpr_planner.kernels`.

The operations: the pose metric from one pose to every tree node (:meth:`Backend.pose_distances`),
the transition law for one pose (:meth:`Backend.transition`), the star of candidate edges into a
new node — their samples, ONE margin call, the back-to-back layout, the γC test and, for an
objective with a compiled form, the costs (:meth:`Backend.star`) — and the AFG candidates from the
sampler's drawn numbers (:meth:`Backend.afg_candidates`).

The choice is made once: at import, numba when it is importable and the environment does not
say ``CDPR_PLANNER_JIT=0`` (or false/no/off), else numpy. :func:`current` is that choice;
:func:`select` changes it for the objects built afterwards (tests and notebooks: ``with
using("numpy"): ...``). A :class:`~cdpr_planner.tree.Tree`, a
:class:`~cdpr_planner.validity.ValidityModel` and a sampler take the backend when they are built
and keep it: nothing asks "is numba on?" per call. :func:`warm_up` compiles the numba kernels
(or loads them from numba's on-disk cache) now instead of in the first plan; the process-wide
warm-up of a node is :func:`cdpr_planner.warmup.warm_up`.
"""
from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import time
from dataclasses import dataclass
from typing import Callable, Iterator, Protocol

import numpy as np
from numpy.typing import NDArray

from cdpr_model.rotations import pose_motion, quaternion_multiply, slerp, yaw_quaternion

from .interfaces import DeficitCost
from .kernels import Kernels, compile_kernels
from .transition import pose_distance

__all__ = ["AVAILABLE", "Backend", "NumbaBackend", "NumpyBackend", "StarLayout", "current", "layout_rows",
           "select", "using", "warm_up"]

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
#: ``margins(poses (N, 7)) -> (γC (N,), γD (N,))`` (the validity model's counted margin call)
MarginPairFn = Callable[[Array], tuple[Array, Array]]

#: numba importable and not switched off by ``CDPR_PLANNER_JIT``
AVAILABLE = (importlib.util.find_spec("numba") is not None
             and os.environ.get("CDPR_PLANNER_JIT", "1").strip().lower() not in ("0", "false", "no", "off"))


@dataclass(frozen=True)
class StarLayout:
    """The star of J candidate edges ``sources[j] → target`` laid out back to back.

    Edge j's samples (source, inner samples, target) are ``[offsets[j], offsets[j + 1])`` of
    ``capacity``/``dexterity``/``arc``; its inner samples are rows ``[starts[j], starts[j] +
    inner[j])`` of ``samples``. ``costs`` is None when the backend did not cost the edges."""

    target_margins: tuple[float, float]
    capacity: Array
    dexterity: Array
    arc: Array
    offsets: IntArray
    ok: BoolArray
    costs: Array | None
    samples: Array
    inner: IntArray
    extra_margins: tuple[Array, Array]


def layout_rows(inner: IntArray) -> tuple[IntArray, IntArray]:
    """``(pick, offsets)`` of the back-to-back layout of edges with ``inner[j]`` inner samples:
    row r of the layout is row ``pick[r]`` of ``[target, inner samples..., sources...]``."""
    j_count = inner.shape[0]
    n_pts = int(inner.sum())
    starts = np.cumsum(inner) - inner
    size = inner + 2
    offsets = np.zeros(j_count + 1, dtype=np.int64)
    np.cumsum(size, out=offsets[1:])
    total = int(offsets[-1])
    local = np.arange(total) - np.repeat(offsets[:-1], size)        # 0 .. inner_j + 1
    src = np.repeat(np.arange(j_count), size)
    pick = np.where(local == 0, 1 + n_pts + src,
                    np.where(local == np.repeat(size - 1, size), 0, 1 + np.repeat(starts, size) + local - 1))
    return pick.astype(np.int64), offsets


class Backend(Protocol):
    """The operations the search needs, in one implementation."""

    name: str

    def pose_distances(self, poses: Array, n: int, pose: Array, w: float, alive: BoolArray) -> Array:
        """Pose metric from ``poses[:n]`` to ``pose``; inf where not ``alive``: ``(n,)``."""
        ...

    def transition(self, a: Array, b: Array, lam: float) -> Array:
        """Eqs. 12–13 for one pose ``a → b`` at ``lam``: ``(7,)``."""
        ...

    def star(self, sources: Array, source_capacity: Array, source_dexterity: Array, target: Array,
             lengths: Array, resolution: float, margins: MarginPairFn, extra: Array | None,
             threshold: float, cost: DeficitCost | None) -> StarLayout:
        """Sample every edge ``sources[j] → target`` ≤ ``resolution`` apart (``lengths``: their
        pose-metric lengths), evaluate the margins at [target, samples, extra] in ONE call of
        ``margins``, lay the edges out and test γC ≥ ``threshold``; cost them when ``cost`` is
        given and the backend can (else ``costs`` is None)."""
        ...

    def afg_candidates(self, centres: Array, dist: Array, psi: Array, phi: Array, omega: Array,
                       lam: Array) -> Array:
        """AFG candidates ``(n, 7)`` from their centres and the drawn numbers (eqs. 14–16)."""
        ...

    def warm_up(self) -> float:
        """Prepare now (compile); the seconds it took."""
        ...


class NumpyBackend:
    """Vectorized numpy: the oracle."""

    name = "numpy"

    def pose_distances(self, poses: Array, n: int, pose: Array, w: float, alive: BoolArray) -> Array:
        d = pose_distance(poses[:n], pose, w)
        d[~alive[:n]] = math.inf
        return d

    def transition(self, a: Array, b: Array, lam: float) -> Array:
        return pose_motion(a, b, lam)

    def star(self, sources: Array, source_capacity: Array, source_dexterity: Array, target: Array,
             lengths: Array, resolution: float, margins: MarginPairFn, extra: Array | None,
             threshold: float, cost: DeficitCost | None) -> StarLayout:
        j_count = sources.shape[0]
        nseg = np.maximum(1, np.ceil(lengths / resolution - 1e-12)).astype(np.int64)
        inner = nseg - 1
        n_pts = int(inner.sum())
        owner = np.repeat(np.arange(j_count), inner)
        starts = np.cumsum(inner) - inner
        k = np.arange(n_pts) - np.repeat(starts, inner) + 1
        frac = k / np.repeat(nseg, inner)
        pts = pose_motion(sources[owner], np.broadcast_to(target, (n_pts, 7)), frac)
        n_extra = 0 if extra is None else extra.shape[0]
        parts = [target[None], pts] + ([extra] if extra is not None else [])
        c_all, d_all = margins(np.concatenate(parts))
        pick, offsets = layout_rows(inner)
        size = inner + 2
        local = np.arange(int(offsets[-1])) - np.repeat(offsets[:-1], size)
        pool_c = np.concatenate([c_all[:1 + n_pts], source_capacity])
        pool_d = np.concatenate([d_all[:1 + n_pts], source_dexterity])
        cap, dex = pool_c[pick], pool_d[pick]
        arc: Array = (local * np.repeat(lengths / nseg, size)).astype(np.float64, copy=False)
        ok = np.minimum.reduceat(cap, offsets[:-1]) >= threshold if j_count else np.zeros(0, bool)
        o = 1 + n_pts
        return StarLayout((float(c_all[0]), float(d_all[0])), cap, dex, arc, offsets, ok, None, pts, inner,
                          (c_all[o:o + n_extra], d_all[o:o + n_extra]))

    def afg_candidates(self, centres: Array, dist: Array, psi: Array, phi: Array, omega: Array,
                       lam: Array) -> Array:
        n = centres.shape[0]
        sp = np.sin(psi)
        directions = np.stack([sp * np.cos(phi), sp * np.sin(phi), np.cos(psi)], axis=1)
        out = np.empty((n, 7))
        out[:, :3] = centres[:, :3] + dist[:, None] * directions
        centre_q = centres[:, 3:]
        turned = quaternion_multiply(yaw_quaternion(omega), centre_q)
        out[:, 3:] = slerp(centre_q, turned, lam)
        return out

    def warm_up(self) -> float:
        return 0.0


class NumbaBackend:
    """The compiled loops of :mod:`cdpr_planner.kernels` (compiled at the first use or :meth:`warm_up`)."""

    name = "numba"

    def __init__(self) -> None:
        self._k: Kernels | None = None
        #: seconds the first use took to compile or load the kernels (None: not yet)
        self.compile_seconds: float | None = None

    def _kernels(self) -> Kernels:
        if self._k is None:
            t0 = time.perf_counter()
            k = compile_kernels()
            _exercise(k)
            self._k = k
            self.compile_seconds = time.perf_counter() - t0
        return self._k

    def pose_distances(self, poses: Array, n: int, pose: Array, w: float, alive: BoolArray) -> Array:
        out = np.empty(n)
        self._kernels().pose_distances(poses, n, np.ascontiguousarray(pose, dtype=np.float64), float(w), alive, out)
        return out

    def transition(self, a: Array, b: Array, lam: float) -> Array:
        out = np.empty(7)
        self._kernels().transition(np.ascontiguousarray(a), np.ascontiguousarray(b), float(lam), out)
        return out

    def star(self, sources: Array, source_capacity: Array, source_dexterity: Array, target: Array,
             lengths: Array, resolution: float, margins: MarginPairFn, extra: Array | None,
             threshold: float, cost: DeficitCost | None) -> StarLayout:
        k = self._kernels()
        j_count = sources.shape[0]
        total_length = float(lengths.sum()) if j_count else 0.0
        if j_count == 0 or not (0.0 <= total_length < math.inf):
            # no edge, or a length that is not a finite number: the numpy code decides
            return _NUMPY.star(sources, source_capacity, source_dexterity, target, lengths, resolution, margins,
                               extra, threshold, cost)
        target = np.ascontiguousarray(target, dtype=np.float64)
        lengths = np.ascontiguousarray(lengths, dtype=np.float64)
        nseg, inner = np.empty(j_count, dtype=np.int64), np.empty(j_count, dtype=np.int64)
        # Σ (nseg − 1) ≤ Σ ceil(L/res) ≤ ΣL/res + J: room for every inner sample
        buf = np.empty((int(total_length / resolution) + j_count + 1, 7))
        r = k.edge_samples(np.ascontiguousarray(sources), target, lengths, float(resolution), nseg, inner, buf)
        if r < 0:
            return _NUMPY.star(sources, source_capacity, source_dexterity, target, lengths, resolution, margins,
                               extra, threshold, cost)
        pts = buf[:r]
        n_extra = 0 if extra is None else extra.shape[0]
        parts = [target[None], pts] + ([extra] if extra is not None else [])
        c_all, d_all = margins(np.concatenate(parts))
        c_all = np.ascontiguousarray(c_all, dtype=np.float64)
        d_all = np.ascontiguousarray(d_all, dtype=np.float64)
        total = int(inner.sum()) + 2 * j_count
        cap, dex, arc = np.empty(total), np.empty(total), np.empty(total)
        offsets = np.empty(j_count + 1, dtype=np.int64)
        ok = np.empty(j_count, dtype=np.bool_)
        costs = np.full(j_count, np.nan)
        w = cost if cost is not None else DeficitCost(0.0, 0.0, 0.0, 0.0)
        k.edge_layout(c_all, d_all, np.ascontiguousarray(source_capacity, dtype=np.float64),
                      np.ascontiguousarray(source_dexterity, dtype=np.float64), inner, nseg, lengths,
                      float(threshold), cost is not None, float(w.capacity_weight), float(w.dexterity_weight),
                      float(w.gamma_max), float(w.length_weight), cap, dex, arc, offsets, ok, costs)
        o = 1 + r
        return StarLayout((float(c_all[0]), float(d_all[0])), cap, dex, arc, offsets, ok,
                          costs if cost is not None else None, pts, inner,
                          (c_all[o:o + n_extra], d_all[o:o + n_extra]))

    def afg_candidates(self, centres: Array, dist: Array, psi: Array, phi: Array, omega: Array,
                       lam: Array) -> Array:
        out = np.empty((centres.shape[0], 7))
        self._kernels().afg_candidates(np.ascontiguousarray(centres), dist, psi, phi, omega, lam, out)
        return out

    def warm_up(self) -> float:
        t0 = time.perf_counter()
        self._kernels()
        return time.perf_counter() - t0


def _exercise(k: Kernels) -> None:
    """Run every kernel once on tiny inputs (numba compiles per signature at the first call)."""
    p = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]])
    k.pose_distances(p, 2, p[1], 0.25, np.ones(2, dtype=np.bool_), np.empty(2))
    k.transition(p[0], p[1], 0.5, np.empty(7))
    L = np.array([0.05])
    ns, inner = np.empty(1, dtype=np.int64), np.empty(1, dtype=np.int64)
    r = k.edge_samples(p[:1], p[1], L, 0.01, ns, inner, np.empty((8, 7)))
    t = int(inner.sum()) + 2
    k.edge_layout(np.ones(1 + r), np.ones(1 + r), np.ones(1), np.ones(1), inner, ns, L, 0.0, True, 1.0, 1.0,
                  2.0, 0.1, np.empty(t), np.empty(t), np.empty(t), np.empty(2, dtype=np.int64),
                  np.empty(1, dtype=np.bool_), np.empty(1))
    one = np.ones(1)
    k.afg_candidates(p[:1], one, one, one, one, 0.5 * one, np.empty((1, 7)))


_NUMPY = NumpyBackend()
_NUMBA: NumbaBackend | None = NumbaBackend() if AVAILABLE else None
_current: Backend = _NUMBA if _NUMBA is not None else _NUMPY


def current() -> Backend:
    """The backend new trees, validity models and samplers take."""
    return _current


def select(name: str) -> Backend:
    """Make ``"numba"``, ``"numpy"`` or ``"auto"`` (numba when :data:`AVAILABLE`) the current
    backend; ValueError for an unknown name or numba when it is not available."""
    global _current
    if name == "numpy":
        _current = _NUMPY
    elif name in ("numba", "auto"):
        if _NUMBA is None:
            if name == "auto":
                _current = _NUMPY
                return _current
            raise ValueError("the numba backend is not available (numba not installed, or CDPR_PLANNER_JIT=0)")
        _current = _NUMBA
    else:
        raise ValueError(f"unknown planner backend {name!r}; expected 'numba', 'numpy' or 'auto'")
    return _current


@contextlib.contextmanager
def using(name: str) -> Iterator[Backend]:
    """``with using("numpy"): ...`` — objects built inside take that backend."""
    before = _current
    try:
        yield select(name)
    finally:
        _select_object(before)


def _select_object(backend: Backend) -> None:
    global _current
    _current = backend


def warm_up() -> float:
    """Compile (or load from numba's on-disk cache) the current backend's kernels now; seconds (0 for numpy)."""
    return _current.warm_up()
