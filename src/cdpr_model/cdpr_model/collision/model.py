"""What every collision check shares: the bodies as arrays, the FCL objects and the pair geometry.

:class:`CollisionModel` is built once per scene (robot + obstacles + thresholds). It holds

* the per-scene constants of the broad phase (exit points ``A``, platform anchors ``b``, the
  platform's half extents and corners, cable pairs and their shared end points, obstacle
  frames, half extents and bounding radii, and the squared thresholds of the single-query
  paths);
* the narrow phase: python-fcl objects built once and moved per query, and the three GJK
  distance calls (segment, convex hull, platform box) with a call counter;
* the pair geometry used by several checks: anchors at poses, cables in the platform frame,
  the floor/frame gap and the cable/cable distances (the general Ericson routine and the
  Gram form for cables without shared end points).

Lengths in metres; the checks themselves live in :mod:`.state`, :mod:`.motion` and
:mod:`.distance`.

Obstacles become convex *bodies* (:class:`Body`, :func:`bodies_of`): a primitive is one body, a
mesh one body per convex part (:func:`cdpr_model.meshes.convex_parts`); the checks loop over
bodies and name a body by its obstacle's id. Bodies are cached per obstacle and
:meth:`CollisionModel.with_obstacles` reuses the robot's half of the model, so a scene change
(one obstacle added or moved) costs only the arrays of the bodies, not a rebuild.

Exit pulleys (``robot.pulleys``): a cable's straight span starts at the pulley's leaving
(tangent) point C_i, which moves with the pose. :meth:`CollisionModel.cable_exits` gives C at
poses and :meth:`CollisionModel.at_exits` the same model with the cables starting there, which
the pose queries of :class:`cdpr_model.scene.Scene` use pose by pose (the arc on the pulley is
not a collision body); the motion checks (:mod:`.motion`) follow C along the motion. Without
pulleys ``A`` is the fixed exit point and nothing changes.
"""
from __future__ import annotations

import copy
import math
import weakref
from dataclasses import dataclass
from typing import Sequence

import fcl
import numpy as np
from numpy.typing import NDArray

from .. import geometry as geo
from ..meshes import ConvexPart
from ..robot import RobotModel
from ..rotations import rotation_matrices, rotation_z_to
from ..scenario import Obstacle

Array = NDArray[np.float64]

#: Body kinds: the primitives and a convex part of a mesh (checked like a cylinder: slab tests on
#: its box, then GJK on the part's hull).
KIND_BOX, KIND_SPHERE, KIND_CYLINDER, KIND_CONVEX = 0, 1, 2, 3
_KIND = {"box": KIND_BOX, "sphere": KIND_SPHERE, "cylinder": KIND_CYLINDER}
#: ``(v * v) @ ONES3`` = squared norms over the last axis (one call, faster than einsum/sum).
ONES3 = np.ones(3)


@dataclass(frozen=True, eq=False)
class Body:
    """One convex collision body of an obstacle in the base frame: a primitive, or one convex
    part of a mesh. ``centre``/``rotation``/``half_extents`` give a box holding it (the
    primitive's own box; a part's axis-aligned box in the mesh frame), ``radius`` a sphere about
    ``centre`` holding it, ``sphere_radius`` the radius of a sphere primitive (else 0)."""

    owner: str
    kind: int
    centre: Array
    rotation: Array
    half_extents: Array
    radius: float
    sphere_radius: float
    fcl_object: fcl.CollisionObject
    planes: Array          # (F, 4) supporting planes n·x <= d in the base frame (a convex part; else empty)
    solid: bool            # the planes' intersection is the body (a full-dimensional part)


_BODIES: "weakref.WeakKeyDictionary[Obstacle, tuple[Body, ...]]" = weakref.WeakKeyDictionary()
_PART_GEOMETRY: "weakref.WeakKeyDictionary[ConvexPart, fcl.Convex]" = weakref.WeakKeyDictionary()
_PART_PLANES: "weakref.WeakKeyDictionary[ConvexPart, tuple[Array, bool]]" = weakref.WeakKeyDictionary()


def part_planes(part: ConvexPart) -> Array:
    """Supporting planes ``(F, 4)`` ``(n, d)`` of a convex part in the mesh frame: one per face
    direction of its hull (coplanar faces merged), ``n`` outward unit normals, ``d = max n·v``
    over every vertex, so the whole part is behind each plane (``n·x <= d``); for a hull of full
    dimension (:func:`part_is_solid`) their intersection is the hull. Cached per part."""
    return _planes_and_solid(part)[0]


def part_is_solid(part: ConvexPart) -> bool:
    """Whether the part's hull has full dimension (its planes' intersection is the part)."""
    return _planes_and_solid(part)[1]


def _planes_and_solid(part: ConvexPart) -> tuple[Array, bool]:
    cached = _PART_PLANES.get(part)
    if cached is None:
        v, f = part.vertices, part.faces
        if f.shape[0] == 0:
            got = np.zeros((0, 4))
        else:
            n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
            norm = np.linalg.norm(n, axis=1)
            keep = norm > 1e-12 * max(float(np.abs(v).max()), 1.0) ** 2
            n = n[keep] / norm[keep, None]
            inward = np.einsum("fc,fc->f", n, v.mean(axis=0) - v[f[keep, 0]]) > 0
            n[inward] = -n[inward]
            n = np.unique(np.round(n, 12), axis=0)
            n /= np.linalg.norm(n, axis=1)[:, None]
            got = np.concatenate([n, (n @ v.T).max(axis=1)[:, None]], axis=1)
        got.flags.writeable = False
        solid = bool(v.shape[0] >= 4 and f.shape[0] >= 4 and np.linalg.matrix_rank(v - v.mean(axis=0), tol=1e-9) == 3)
        cached = (got, solid)
        _PART_PLANES[part] = cached
    return cached


def bodies_of(obstacle: Obstacle) -> tuple[Body, ...]:
    """The collision bodies of an obstacle (cached per obstacle object; a moved obstacle
    reuses its mesh's convex parts and their FCL geometry)."""
    got = _BODIES.get(obstacle)
    if got is None:
        got = _make_bodies(obstacle)
        _BODIES[obstacle] = got
    return got


def _make_bodies(ob: Obstacle) -> tuple[Body, ...]:
    rot = ob.rotation
    pos = np.array(ob.pose[:3], dtype=np.float64)
    if ob.mesh is None:
        sphere_r = float(ob.dimensions[0]) if ob.shape == "sphere" else 0.0
        obj = fcl.CollisionObject(ob.fcl_geometry(), fcl.Transform(rot, pos))
        return (Body(ob.id, _KIND[ob.shape], pos, rot, np.array(ob.half_extents), ob.bounding_radius, sphere_r, obj,
                     np.zeros((0, 4)), False),)
    out = []
    for part in ob.mesh.parts:
        geom = _PART_GEOMETRY.get(part)
        if geom is None:
            geom = fcl.Convex(np.ascontiguousarray(part.vertices, dtype=np.float64), 0, [])
            _PART_GEOMETRY[part] = geom
        obj = fcl.CollisionObject(geom, fcl.Transform(rot, pos))
        local = part_planes(part)
        n = local[:, :3] @ rot.T                                             # normals in the base frame
        planes = np.concatenate([n, (local[:, 3] + n @ pos)[:, None]], axis=1)
        solid = part_is_solid(part)
        out.append(Body(ob.id, KIND_CONVEX, pos + rot @ part.centre, rot, np.array(part.half_extents),
                        float(part.radius), 0.0, obj, planes, solid))
    return tuple(out)


class CollisionModel:
    """Bodies, thresholds and narrow phase of one scene (see the module doc). Immutable apart
    from the FCL objects moved per query and the ``fcl_calls`` counter."""

    def __init__(self, robot: RobotModel, obstacles: Sequence[Obstacle], *, safety_clearance: float,
                 floor_z: float, contact_tolerance: float, shared_end_exclusion: float,
                 anchor_exclusion: float, motion_tolerance: float, cable_platform_clearance: float):
        self.robot = robot
        self.obstacles = list(obstacles)
        self.safety_clearance = c = float(safety_clearance)
        self.floor_z = float(floor_z)
        self.contact_tolerance = float(contact_tolerance)
        self.shared_end_exclusion = float(shared_end_exclusion)
        self.anchor_exclusion = float(anchor_exclusion)
        self.motion_tolerance = float(motion_tolerance)
        self.cable_platform_clearance = float(cable_platform_clearance)
        # ---------------------------------------------------------------- robot
        self.m = m = robot.num_cables
        self.r = r = float(robot.cable_radius)
        self.A = np.array(robot.exit_points, dtype=np.float64)                  # (m, 3) base frame
        self.b = np.array(robot.anchor_points, dtype=np.float64)                # (m, 3) platform frame
        self.hp = 0.5 * np.array(robot.platform_size, dtype=np.float64)
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
        self.corners = signs * self.hp                                          # (8, 3) platform frame
        self.rho_p = float(np.linalg.norm(self.hp))                             # platform points' max |x_b|
        self.rho_b = np.linalg.norm(self.b, axis=1)                             # (m,) anchors' |b_i|
        self.lo = np.array(robot.frame_min, dtype=np.float64)
        self.lo[2] = self.floor_z                                               # floor replaces the bottom
        self.hi = np.array(robot.frame_max, dtype=np.float64)
        self.lo_tol = self.lo - self.contact_tolerance
        self.hi_tol = self.hi + self.contact_tolerance
        self.cp_half = self.hp + r + self.cable_platform_clearance              # cable/platform slab box
        # Cable pairs and shared end points.
        ii, kk = np.triu_indices(m, 1)
        self.pi, self.pk = ii, kk
        self.shared_b = np.all(np.abs(self.b[ii] - self.b[kk]) < 1e-9, axis=1)
        self.shared_a = np.all(np.abs(self.A[ii] - self.A[kk]) < 1e-9, axis=1)
        self.shared = self.shared_a | self.shared_b
        # Cable/cable by the Gram form of Ericson's closest points (segments A_i + s d_i with
        # A fixed): every dot product comes from two (m, m) matrix products, no (P, 3) temporaries.
        self.cc_lean = not bool(np.any(self.shared))
        self._cc_ig = np.concatenate([ii * m + ii, kk * m + kk, ii * m + kk])                  # a, e, b in G
        self._cc_ix = np.concatenate([ii * m + ii, ii * m + kk, kk * m + ii, kk * m + kk])     # in X
        self._cc_rr = np.sum((self.A[ii] - self.A[kk]) ** 2, axis=1)                         # (P,)
        self.cc_need2 = (c + 2.0 * r) ** 2
        self._set_obstacles(obstacles)
        self._new_scratch()

    def _new_scratch(self) -> None:
        """The narrow phase's objects moved per query (one set per model: models may be used
        from different threads) and the call counter."""
        robot = self.robot
        self._cap = fcl.Capsule(0.0, 1.0)            # a bare segment; radii are added to thresholds
        self._cap_obj = fcl.CollisionObject(self._cap)
        self._plat_obj = fcl.CollisionObject(fcl.Box(*map(float, robot.platform_size)))
        self.plat_local = fcl.CollisionObject(fcl.Box(*map(float, robot.platform_size)))    # at identity
        self._dreq = fcl.DistanceRequest()
        self._dres = fcl.DistanceResult()
        self._dres.min_distance = -math.inf          # never updated: we only use the return value
        self.fcl_calls = 0                           # narrow-phase counter (for benchmarks/profiling)

    def _set_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """The per-body arrays of the broad phase and the bodies' FCL objects."""
        r, c = self.r, self.safety_clearance
        self.obstacles = list(obstacles)
        bodies = [b for o in self.obstacles for b in bodies_of(o)]
        self.bodies = bodies
        self.body_ids = [b.owner for b in bodies]                               # obstacle id of each body
        self.K = K = len(bodies)
        self.oR = np.array([b.rotation for b in bodies], dtype=np.float64).reshape(K, 3, 3)   # body -> base
        self.oc = np.array([b.centre for b in bodies], dtype=np.float64).reshape(K, 3)
        self.oh = np.array([b.half_extents for b in bodies], dtype=np.float64).reshape(K, 3)
        self.orad = np.array([b.radius for b in bodies], dtype=np.float64).reshape(K)
        kind = np.array([b.kind for b in bodies], dtype=int).reshape(K)
        self.is_box = kind == KIND_BOX
        self.is_sphere = kind == KIND_SPHERE
        self.any_sphere = bool(self.is_sphere.any())
        self.osph_r = np.array([b.sphere_radius for b in bodies], dtype=np.float64).reshape(K)
        self.A_loc = np.einsum("mkc,kcd->mkd", self.A[:, None, :] - self.oc[None], self.oR)   # (m, K, 3)
        # Cable/obstacle bounding spheres: centre-to-segment distance by |OA - t d|^2.
        self.OA = self.oc[None, :, :] - self.A[:, None, :]                      # (m, K, 3)
        self.OA2 = np.sum(self.OA ** 2, axis=2)                                 # (m, K)
        self.sph_thr2 = np.where(self.is_sphere, (self.osph_r + r + c) ** 2, -1.0).reshape(K)
        self.near_thr2 = np.where(self.is_sphere, -1.0, (self.orad + r + c) ** 2).reshape(K)
        self.plat_thr2 = ((self.rho_p + self.orad + c) ** 2).reshape(K)
        self.fcl_obs = [b.fcl_object for b in bodies]
        # Supporting planes of the convex parts (the compiled broad phases' exact separation and
        # intersection tests): body k's planes are rows face_start[k]:face_start[k + 1].
        counts = [b.planes.shape[0] for b in bodies]
        self.face_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.face_planes = (np.concatenate([b.planes for b in bodies]) if bodies else np.zeros((0, 4))).reshape(-1, 4)
        self.solid = np.array([b.solid for b in bodies], dtype=bool).reshape(K)

    def with_obstacles(self, obstacles: Sequence[Obstacle]) -> "CollisionModel":
        """This model with other obstacles: the robot's half (exit points, anchors, cable pairs,
        thresholds) shared, the bodies' arrays rebuilt from cached bodies, fresh narrow-phase
        scratch objects and counter (the compiled kernels' constants are rebuilt on first use)."""
        g = copy.copy(self)
        g.__dict__.pop("_jit_consts", None)
        g.__dict__.pop("_jit_motion_consts", None)
        g._new_scratch()
        g._set_obstacles(obstacles)
        return g

    # ------------------------------------------------------------------ narrow phase (FCL / GJK)
    def segment_distance(self, a: Array, b: Array, obj: fcl.CollisionObject) -> float:
        """GJK distance [m] between the segment ``a -> b`` and an FCL object (0 if they meet)."""
        d = b - a
        length = float(np.linalg.norm(d))
        self._cap.lz = length
        self._cap_obj.setTransform(fcl.Transform(rotation_z_to(d / length), 0.5 * (a + b)))
        self.fcl_calls += 1
        return max(float(fcl.distance(self._cap_obj, obj, self._dreq, self._dres)), 0.0)

    def convex_distance(self, verts: Array, obj: fcl.CollisionObject) -> float:
        """GJK distance [m] between the convex hull of ``verts`` and an FCL object (0 if they meet)."""
        hull = fcl.CollisionObject(fcl.Convex(np.ascontiguousarray(verts, dtype=np.float64), 0, []))
        self.fcl_calls += 1
        return max(float(fcl.distance(hull, obj, self._dreq, self._dres)), 0.0)

    def triangle_distance(self, a: Array, b0: Array, b1: Array, obj: fcl.CollisionObject) -> float:
        """GJK distance [m] between the triangle swept by a cable (``a`` fixed, its other end
        moving ``b0 -> b1``) and an FCL object; a segment when the end does not move."""
        if np.linalg.norm(b1 - b0) < 1e-9:
            return self.segment_distance(a, b0, obj)
        return self.convex_distance(np.stack([a, b0, b1]), obj)

    def platform_distance(self, pose: Array, rot: Array, obj: fcl.CollisionObject) -> float:
        """GJK distance [m] between the platform box at ``pose`` (rotation ``rot``) and an object."""
        self._plat_obj.setTransform(fcl.Transform(rot, pose[:3]))
        self.fcl_calls += 1
        return max(float(fcl.distance(self._plat_obj, obj, self._dreq, self._dres)), 0.0)

    # ------------------------------------------------------------------ pair geometry at states
    def anchors(self, poses: Array) -> tuple[Array, Array]:
        """Rotations ``(N, 3, 3)`` and cable anchors ``B`` ``(N, m, 3)`` (base frame) at poses ``(N, 7)``."""
        rot = rotation_matrices(poses[:, 3:])
        B = poses[:, None, :3] + np.einsum("nij,mj->nmi", rot, self.b)
        return rot, B

    def platform_cables(self, poses: Array, rot: Array) -> tuple[Array, Array, NDArray[np.bool_]]:
        """Cables in the platform frame, anchor neighbourhood removed: (N, m, 3) start/end, void mask."""
        Ap = np.einsum("nji,nmj->nmi", rot, self.A[None] - poses[:, None, :3])       # R^T (A - p)
        v = Ap - self.b[None]
        length = np.linalg.norm(v, axis=-1)
        e = self.anchor_exclusion
        start = self.b[None] + (e / np.maximum(length, 1e-12))[..., None] * v
        return start, Ap, length <= e

    def frame_gap(self, corners_world: Array) -> Array:
        """Signed distance (N,) of the platform corners to floor and frame walls [m] (inside > 0)."""
        gap_lo = corners_world - self.lo
        gap_hi = self.hi - corners_world
        gap: Array = np.minimum(gap_lo.min(axis=(-2, -1)), gap_hi.min(axis=(-2, -1)))
        return gap

    # ------------------------------------------------------------------ cable/cable distances
    def cable_cable_gap(self, A: Array, B: Array) -> Array:
        """Surface distance between cable pairs (..., P) [m], shared ends excluded (inf if void)."""
        e = self.shared_end_exclusion
        i, k = self.pi, self.pk
        Ai, Bi, Ak, Bk = A[..., i, :], B[..., i, :], A[..., k, :], B[..., k, :]
        vi, vk = Ai - Bi, Ak - Bk                                                     # anchor -> exit
        li = np.linalg.norm(vi, axis=-1)
        lk = np.linalg.norm(vk, axis=-1)
        ui, uk = vi / li[..., None], vk / lk[..., None]
        sb, sa = self.shared_b, self.shared_a
        Bi = np.where(sb[:, None], Bi + e * ui, Bi)
        Bk = np.where(sb[:, None], Bk + e * uk, Bk)
        Ai = np.where(sa[:, None], Ai - e * ui, Ai)
        Ak = np.where(sa[:, None], Ak - e * uk, Ak)
        need = (sb.astype(int) + sa.astype(int)) * e
        void = (li <= need) | (lk <= need)
        d = geo.segment_segment_distance(Bi, Ai, Bk, Ak) - 2.0 * self.r
        return np.where(void, np.inf, d)

    def cc_gaps(self, dB: Array, pairs: NDArray[np.intp] | None = None, B: Array | None = None) -> Array:
        """Cable/cable surface distances (..., P) [m] of the cables ``A_i -> B_i = A_i + dB_i``
        (``dB (..., m, 3)``; ``B`` if already known), restricted to ``pairs`` if given. The Gram
        form when it applies, else the general segment/segment routine."""
        if self.cc_lean and float(((dB * dB) @ ONES3).min()) > 1e-12:
            return np.sqrt(self.cc_sqdist(dB, pairs)) - 2.0 * self.r
        B = dB + self.A if B is None else B
        gap = self.cable_cable_gap(np.broadcast_to(self.A, B.shape), B)
        return gap if pairs is None else gap[..., pairs]

    def cc_sqdist(self, dB: Array, sel: NDArray[np.intp] | None = None) -> Array:
        """Squared distances (..., P) between the cable segments A_i -> A_i + dB_i [m^2].

        Only valid when no two cables share an end point and no cable is degenerate (the
        caller checks ``cc_lean`` and the lengths). ``sel`` restricts to some pairs.
        """
        m = self.m
        lead = dB.shape[:-2]
        G = (dB @ np.swapaxes(dB, -1, -2)).reshape(lead + (m * m,))                    # d_i . d_k
        X = (dB.reshape(-1, 3) @ self.A.T).reshape(lead + (m * m,))                    # d_i . A_k
        if sel is None:
            ig, ix, rr, P = self._cc_ig, self._cc_ix, self._cc_rr, self.pi.size
        else:
            P = sel.size
            ig = self._cc_ig.reshape(3, -1)[:, sel].ravel()
            ix = self._cc_ix.reshape(4, -1)[:, sel].ravel()
            rr = self._cc_rr[sel]
        g = G[..., ig]
        x = X[..., ix]
        a, e, b = g[..., :P], g[..., P:2 * P], g[..., 2 * P:]
        cc = x[..., :P] - x[..., P:2 * P]                   # d_i . (A_i - A_k)
        f = x[..., 2 * P:3 * P] - x[..., 3 * P:]            # d_k . (A_i - A_k)
        ae = a * e
        denom = ae - b * b
        num = b * f - cc * e
        par = denom <= 1e-12 * ae                           # parallel: any s is a closest point, take 0
        if par.any():
            s = np.where(par, 0.0, np.minimum(np.maximum(num / np.where(par, 1.0, denom), 0.0), 1.0))
        else:
            s = np.minimum(np.maximum(num / denom, 0.0), 1.0)
        t = (b * s + f) / e
        out = (t < 0.0) | (t > 1.0)
        t = np.minimum(np.maximum(t, 0.0), 1.0)
        s = np.where(out, np.minimum(np.maximum((b * t - cc) / a, 0.0), 1.0), s)
        # |(A_i - A_k) + s d_i - t d_k|^2 expanded (terms ~10 m^2: error ~1e-14 m^2, i.e. 1e-12 m here)
        d2: Array = np.maximum(rr + s * (s * a + 2.0 * cc) - t * (2.0 * f - t * e + 2.0 * s * b), 0.0)
        return d2

    # ------------------------------------------------------------------ exit pulleys
    def cable_exits(self, poses: Array) -> Array | None:
        """Where the cables' straight spans start at validated ``poses (N, 7)``: the pulleys'
        leaving points ``(N, m, 3)``, or None for a robot without pulleys (fixed ``A``)."""
        pulleys = self.robot.pulleys
        if pulleys is None:
            return None
        return pulleys.geometry(self.anchors(poses)[1]).leave_points

    def at_exits(self, exits: Array) -> "CollisionModel":
        """This model with the cables starting at ``exits (m, 3)`` instead of ``A``: every
        constant derived from ``A`` recomputed (same formulas as in ``__init__``; a test pins it
        to a model built on a robot with those exit points), the rest shared."""
        g = copy.copy(self)
        A = np.array(exits, dtype=np.float64).reshape(self.m, 3)
        ii, kk = self.pi, self.pk
        g.A = A
        g.shared_a = np.all(np.abs(A[ii] - A[kk]) < 1e-9, axis=1)
        g.shared = g.shared_a | g.shared_b
        g.cc_lean = not bool(np.any(g.shared))
        g._cc_rr = np.sum((A[ii] - A[kk]) ** 2, axis=1)
        g.A_loc = np.einsum("mkc,kcd->mkd", A[:, None, :] - self.oc[None], self.oR)
        g.OA = self.oc[None, :, :] - A[:, None, :]
        g.OA2 = np.sum(g.OA ** 2, axis=2)
        return g
