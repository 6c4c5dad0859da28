"""Triangle-mesh obstacles: validation, mesh files and convex parts (docs/collision.md#mesh-obstacles).

A :class:`TriangleMesh` is a validated triangle soup in an obstacle's own frame [m] (the
``shape_msgs/Mesh`` of ``cdpr_interfaces/Obstacle.mesh``, or an STL / OBJ / PLY file of a
scenario loaded with trimesh). Bad input raises :class:`MeshError` (code ``MALFORMED_MESH``)
naming what is wrong: no vertices or triangles, more than :data:`MAX_TRIANGLES` triangles or
:data:`MAX_VERTICES` vertices, NaN/inf or absurd (beyond :data:`MAX_COORDINATE`) coordinates,
an index out of range, or only degenerate (zero-area) triangles. Degenerate triangles next to
good ones are dropped (counted in :attr:`TriangleMesh.dropped`): they have no area to hit.

The exact swept-motion checks work on convex sets, so a mesh is split into convex parts
(:func:`convex_parts`, cached per mesh) by cutting its surface with planes (a BSP of the
surface): a cluster of surface pieces is accepted when the convex hull of its pieces lies at
most ``tolerance`` in front of the plane of each of its pieces (its *concavity*; a convex patch
has 0); otherwise it is cut, with the triangles crossing the plane clipped in two, by the
better of two planes through the worst violation (the plane of the piece the hull rises
highest above, and the plane halfway between that piece and that hull vertex). Every piece
lies in the hull of its cluster and the pieces tile the surface, so **the parts' hulls contain
the whole surface by construction** (``tests/unit/collision/test_mesh.py`` verifies it on
sampled surface points). Why not coacd: it took 19 s (256 triangles) to 92 s (a 10,000-triangle
torus) on this 2-core machine — far too slow for a scene change at run time; this takes about a
second for 10,000 triangles and is deterministic, so every node rebuilding a scene from a
message gets the same parts.
"""
from __future__ import annotations

import hashlib
import heapq
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Most triangles a mesh obstacle may have (more: ``MALFORMED_MESH``). 100,000 triangles are a
#: 2.4 MB message and split into parts in a few seconds; a CAD part for a CDPR hall is far below.
MAX_TRIANGLES = 100_000
#: Most vertices a mesh obstacle may have.
MAX_VERTICES = 3 * MAX_TRIANGLES
#: Largest |coordinate| [m] of a vertex (after scaling): beyond it the numbers are not a part of a hall.
MAX_COORDINATE = 1.0e4
#: Default concavity tolerance [m] of the convex parts.
PART_TOLERANCE = 0.01
#: Default cap on the number of convex parts of one mesh (the worst clusters are split first).
MAX_PARTS = 128
#: A triangle is degenerate when twice its area is below this fraction of the squared bounding-box diagonal.
DEGENERATE_AREA = 1e-12
#: Points this far (relative to a set's size) outside its computed hull become extra hull vertices.
_HULL_SLACK = 1e-12
#: Triangles per block when the concavity is evaluated (bounds the temporary memory).
_BLOCK = 4096


class MeshError(ConfigError):
    """A mesh obstacle is malformed (message says what and where)."""

    code = "MALFORMED_MESH"


@dataclass(frozen=True, eq=False)
class ConvexPart:
    """One convex part of a mesh, in the mesh's frame.

    ``vertices (k, 3)`` are the hull's vertices [m] and ``faces (f, 3)`` its triangles (indices
    into ``vertices``; for a flat part a fan of its polygon). ``pieces (n, 3, 3)`` are the
    pieces of the surface the part covers (mesh triangles, or parts of them where a cut
    crossed one; each lies in the hull). ``centre`` / ``half_extents`` give the part's
    axis-aligned box in the mesh frame, ``radius`` the largest distance of a vertex from
    ``centre``; ``concavity`` [m] the largest height of a hull vertex in front of the plane of
    one of its pieces.
    """

    vertices: Array
    faces: IntArray
    pieces: Array
    centre: Array
    half_extents: Array
    radius: float
    concavity: float


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """A validated triangle mesh in an obstacle's frame [m] (see the module doc).

    Build with :meth:`from_arrays` or :meth:`load`; the constructor validates too. ``vertices
    (V, 3)`` float, ``triangles (F, 3)`` vertex indices (degenerate ones removed), ``source``
    names where it came from (a file, ``"message"``), ``dropped`` = degenerate triangles removed.
    """

    vertices: Array
    triangles: IntArray
    source: str = "<memory>"
    dropped: int = 0

    def __post_init__(self) -> None:
        v, t, dropped = _validated(self.vertices, self.triangles, self.source)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t)
        object.__setattr__(self, "dropped", int(self.dropped) + dropped)

    @classmethod
    def from_arrays(cls, vertices: Any, triangles: Any, *, source: str = "<memory>") -> "TriangleMesh":
        """Validate vertices ``(V, 3)`` [m] and triangles ``(F, 3)`` (raises :class:`MeshError`)."""
        return cls(vertices, triangles, source)

    @classmethod
    def load(cls, path: str | Path, *, scale: Any = 1.0, where: str = "mesh") -> "TriangleMesh":
        """An STL / OBJ / PLY file (trimesh), each vertex multiplied by ``scale`` (a number or
        ``[sx, sy, sz]``); errors name ``where`` and the file."""
        import trimesh

        path = Path(path)
        s = _scale(scale, where)
        if not path.is_file():
            raise MeshError(f"{where}: mesh file not found: {path}")
        try:
            loaded = trimesh.load(str(path), force="mesh", process=False)
        except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds; all mean "not a mesh"
            raise MeshError(f"{where}: cannot read mesh file {path}: {type(exc).__name__}: {exc}") from None
        faces = getattr(loaded, "faces", None)
        verts = getattr(loaded, "vertices", None)
        if faces is None or verts is None:
            raise MeshError(f"{where}: {path} holds no triangle mesh")
        return cls(np.asarray(verts, dtype=np.float64) * s, np.asarray(faces), f"{where} ({path.name})")

    @property
    def num_triangles(self) -> int:
        return int(self.triangles.shape[0])

    @cached_property
    def digest(self) -> str:
        """SHA-1 of the vertices and triangles (identical meshes share their convex parts)."""
        h = hashlib.sha1(np.ascontiguousarray(self.vertices).tobytes())
        h.update(np.ascontiguousarray(self.triangles).tobytes())
        return h.hexdigest()

    @cached_property
    def extent(self) -> Array:
        """Largest |coordinate| per axis ``(3,)`` [m]: the half extents of the smallest box
        centred on the mesh frame's origin that holds the mesh."""
        out: Array = np.abs(self.vertices[np.unique(self.triangles)]).max(axis=0)
        return out

    @cached_property
    def radius(self) -> float:
        """Largest distance [m] of a vertex from the mesh frame's origin."""
        used = self.vertices[np.unique(self.triangles)]
        return float(np.sqrt((used * used).sum(axis=1)).max())

    @cached_property
    def closed(self) -> bool:
        """Every edge is shared by exactly two triangles, traversed once in each direction (a
        consistently oriented closed surface)."""
        t = self.triangles
        directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        key = directed[:, 0] * (int(t.max()) + 1) + directed[:, 1]
        rev = directed[:, 1] * (int(t.max()) + 1) + directed[:, 0]
        if np.unique(key).size != key.size:
            return False
        return bool(np.isin(rev, key).all())

    @cached_property
    def parts(self) -> tuple[ConvexPart, ...]:
        """The convex parts with the default tolerance and cap (cached; see :func:`convex_parts`)."""
        return convex_parts(self)

    def triangle_corners(self) -> Array:
        """The triangles' corners ``(F, 3, 3)`` [m]."""
        return self.vertices[self.triangles]


_PART_CACHE: dict[tuple[str, float, int], tuple[ConvexPart, ...]] = {}
_PART_CACHE_SIZE = 32


def convex_parts(mesh: TriangleMesh, tolerance: float = PART_TOLERANCE,
                 max_parts: int = MAX_PARTS) -> tuple[ConvexPart, ...]:
    """Convex parts of ``mesh`` whose hulls contain its whole surface (see the module doc).

    The cluster of largest concavity is cut first, until every concavity is ``<= tolerance``
    [m] or there are ``max_parts`` clusters (then the concavity is what it is: the parts still
    contain the surface; :attr:`ConvexPart.concavity` says how far they reach). On a closed,
    consistently oriented mesh the height is signed (only in front of the outward side: the
    hull behind a convex patch is inside the solid); otherwise both sides count.
    """
    if not (math.isfinite(tolerance) and tolerance >= 0) or max_parts < 1:
        raise ValueError(f"convex_parts: tolerance must be >= 0 and max_parts >= 1, got {tolerance}, {max_parts}")
    key = (mesh.digest, float(tolerance), int(max_parts))
    hit = _PART_CACHE.get(key)
    if hit is not None:
        return hit
    tri = mesh.triangle_corners()
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    signed = mesh.closed
    if signed and _signed_volume(tri) < 0:
        normal = -normal                                  # wound inwards: make the normals point out
    heap = [_cluster(tri, normal, signed, 0)]
    counter = 1
    while len(heap) < max_parts and heap[0].concavity > tolerance:
        worst = heapq.heappop(heap)
        best: tuple[float, float, _Cluster, _Cluster] | None = None
        for plane in worst.cut_planes(signed):
            (ft, fn), (bt, bn) = _clip(worst.pieces, worst.normals, plane)
            if not (ft.shape[0] and bt.shape[0]):
                continue
            a, b = _cluster(ft, fn, signed, counter), _cluster(bt, bn, signed, counter + 1)
            counter += 2
            score = (max(a.concavity, b.concavity), a.concavity + b.concavity)
            if best is None or score < best[:2]:
                best = (score[0], score[1], a, b)
            if best[0] <= 0.5 * worst.concavity:
                break                                     # good enough: skip the other candidate
        if best is None:                                  # no plane separates it (not expected): keep it
            worst.order = -1
            heapq.heappush(heap, worst)
            break
        heapq.heappush(heap, best[2])
        heapq.heappush(heap, best[3])
    parts = []
    for c in sorted(heap, key=lambda e: e.order):
        lo, hi = c.verts.min(axis=0), c.verts.max(axis=0)
        centre = 0.5 * (lo + hi)
        radius = float(np.sqrt(((c.verts - centre) ** 2).sum(axis=1)).max())
        parts.append(ConvexPart(_frozen(c.verts), c.faces, _frozen(c.pieces), _frozen(centre),
                                _frozen(0.5 * (hi - lo)), radius, c.concavity))
    out = tuple(parts)
    if len(_PART_CACHE) >= _PART_CACHE_SIZE:
        _PART_CACHE.pop(next(iter(_PART_CACHE)))
    _PART_CACHE[key] = out
    return out


@dataclass
class _Cluster:
    """Surface pieces ``(n, 3, 3)`` with their outward normals, their hull and its concavity;
    ordered for the heap by concavity, largest first."""

    pieces: Array
    normals: Array
    verts: Array
    faces: IntArray
    concavity: float
    worst_piece: int
    worst_vertex: int
    order: int

    def __lt__(self, other: "_Cluster") -> bool:
        return (-self.concavity, self.order) < (-other.concavity, other.order)

    def cut_planes(self, signed: bool) -> list[Array]:
        """Candidate planes ``(n, d)`` (front: ``n·x > d``) through the worst violation: the
        plane of the worst piece and the plane halfway between it and the worst hull vertex."""
        t = self.pieces[self.worst_piece]
        v = self.verts[self.worst_vertex]
        n = self.normals[self.worst_piece]
        if not signed and (v - t[0]) @ n < 0:
            n = -n
        face = np.concatenate([n, [n @ t[0]]])
        if not signed:
            return [face]                                 # an open surface: its own planes cut it best
        d = v - t.mean(axis=0)
        length = float(np.linalg.norm(d))
        if length == 0:
            return [face]
        d = d / length
        return [np.concatenate([d, [0.5 * (v + t.mean(axis=0)) @ d]]), face]


def _cluster(pieces: Array, normals: Array, signed: bool, order: int) -> _Cluster:
    verts, faces = _hull(pieces.reshape(-1, 3))
    conc, tw, vw = _concavity(normals, np.einsum("fc,fc->f", normals, pieces[:, 0]), verts, signed)
    return _Cluster(pieces, normals, verts, faces, conc, tw, vw, order)


def _clip(tri: Array, normal: Array, plane: Array) -> tuple[tuple[Array, Array], tuple[Array, Array]]:
    """Triangles ``(n, 3, 3)`` (with their normals) split by ``plane``: the pieces in front
    (``n·x > d``) and behind. Vertices within a band of the plane count as on it: a triangle
    with no vertex clearly behind goes in front (unless all of it is on the plane: behind),
    one with none clearly in front goes behind, so touching triangles are not cut into slivers;
    a crossing triangle becomes a triangle on one side and a quadrilateral (two triangles) on
    the other, which together are the triangle."""
    s = tri @ plane[:3] - plane[3]
    band = 1e-9 * max(float(np.abs(tri).max()), 1.0)
    ahead, behind = s > band, s < -band
    to_front = ~behind.any(axis=1) & ahead.any(axis=1)
    to_back = ~ahead.any(axis=1)
    fronts, fn = [tri[to_front]], [normal[to_front]]
    backs, bn = [tri[to_back]], [normal[to_back]]
    mixed = np.flatnonzero(~(to_front | to_back))
    if mixed.size:
        t, sd, nm = tri[mixed], s[mixed], normal[mixed]
        fr = sd > 0
        lone_front = fr.sum(axis=1) == 1                     # the vertex alone on its side is in front
        lone = np.where(lone_front, np.argmax(fr, axis=1), np.argmax(~fr, axis=1))
        order = np.stack([lone, (lone + 1) % 3, (lone + 2) % 3], axis=1)
        t = np.take_along_axis(t, order[:, :, None], axis=1)
        sd = np.take_along_axis(sd, order, axis=1)
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        pab = a + (sd[:, 0] / (sd[:, 0] - sd[:, 1]))[:, None] * (b - a)
        pac = a + (sd[:, 0] / (sd[:, 0] - sd[:, 2]))[:, None] * (c - a)
        alone = np.stack([a, pab, pac], axis=1)
        quad1, quad2 = np.stack([pab, b, c], axis=1), np.stack([pab, c, pac], axis=1)
        lf = lone_front
        fronts += [alone[lf], quad1[~lf], quad2[~lf]]
        fn += [nm[lf], nm[~lf], nm[~lf]]
        backs += [alone[~lf], quad1[lf], quad2[lf]]
        bn += [nm[~lf], nm[lf], nm[lf]]
    return (np.concatenate(fronts), np.concatenate(fn)), (np.concatenate(backs), np.concatenate(bn))


# ============================================================================ helpers
def _validated(vertices: Any, triangles: Any, where: str) -> tuple[Array, IntArray, int]:
    try:
        v = np.array(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeshError(f"{where}: vertices must be numbers (V, 3)") from None
    try:
        t_raw = np.array(triangles)
    except (TypeError, ValueError):
        raise MeshError(f"{where}: triangles must be vertex indices (F, 3)") from None
    if v.size == 0:
        raise MeshError(f"{where}: the mesh has no vertices")
    if t_raw.size == 0:
        raise MeshError(f"{where}: the mesh has no triangles")
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"{where}: vertices must have shape (V, 3), got {v.shape}")
    if t_raw.ndim != 2 or t_raw.shape[1] != 3:
        raise MeshError(f"{where}: triangles must have shape (F, 3), got {t_raw.shape}")
    if t_raw.shape[0] > MAX_TRIANGLES:
        raise MeshError(f"{where}: {t_raw.shape[0]} triangles, more than the cap of {MAX_TRIANGLES} "
                        "(cdpr_model.meshes.MAX_TRIANGLES); simplify the mesh")
    if v.shape[0] > MAX_VERTICES:
        raise MeshError(f"{where}: {v.shape[0]} vertices, more than the cap of {MAX_VERTICES}")
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise MeshError(f"{where}: vertex {k} is not finite: {v[k].tolist()}")
    if np.abs(v).max() > MAX_COORDINATE:
        k = int(np.argmax(np.abs(v).max(axis=1)))
        raise MeshError(f"{where}: vertex {k} {v[k].tolist()} is beyond {MAX_COORDINATE:g} m")
    if t_raw.dtype.kind not in "iu":
        if t_raw.dtype.kind != "f" or not np.all(np.isfinite(t_raw)) or np.any(t_raw != np.round(t_raw)):
            raise MeshError(f"{where}: triangle indices must be integers")
    if np.any(t_raw < 0) or np.any(t_raw >= v.shape[0]):
        k = int(np.argmax(np.any((t_raw < 0) | (t_raw >= v.shape[0]), axis=1)))
        raise MeshError(f"{where}: triangle {k} {np.asarray(t_raw[k]).tolist()} has an index out of range "
                        f"[0, {v.shape[0]})")
    t = t_raw.astype(np.int64)
    c = v[t]
    twice = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
    diag2 = float(((v.max(axis=0) - v.min(axis=0)) ** 2).sum())
    good = (twice > DEGENERATE_AREA * diag2) & (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    if not good.any():
        raise MeshError(f"{where}: every one of the {t.shape[0]} triangles is degenerate (zero area)")
    t = t[good]
    # Merge vertices with identical coordinates (STL files repeat them per triangle): a closed
    # surface is then recognised as one (signed concavity, fewer parts).
    v, inverse = np.unique(v, axis=0, return_inverse=True)
    t = np.ascontiguousarray(inverse.reshape(-1)[t])
    v = np.ascontiguousarray(v)
    v.flags.writeable = False
    t.flags.writeable = False
    return v, t, int((~good).sum())


def _scale(scale: Any, where: str) -> Array:
    try:
        s = np.asarray(scale, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise MeshError(f"{where}.scale: expected a number or [sx, sy, sz], got {scale!r}") from None
    if s.shape not in ((1,), (3,)) or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise MeshError(f"{where}.scale: expected a positive number or [sx, sy, sz], got {scale!r}")
    out: Array = np.broadcast_to(s, (3,)).copy()
    return out


def _frozen(a: Array) -> Array:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.flags.writeable = False
    return a


def _signed_volume(corners: Array) -> float:
    return float(np.einsum("fc,fc->f", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])).sum() / 6.0)


def _concavity(normal: Array, offset: Array, verts: Array, signed: bool) -> tuple[float, int, int]:
    """(height, triangle, hull vertex): the largest height of a hull vertex in front of one of the
    triangles' planes [m] (|height| when ``signed`` is False), and where. The hull is the hull of
    these vertices, so the bound holds for every point of it."""
    best, bt, bv = -np.inf, 0, 0
    for s in range(0, normal.shape[0], _BLOCK):
        h = normal[s:s + _BLOCK] @ verts.T - offset[s:s + _BLOCK, None]
        if not signed:
            h = np.abs(h)
        k = int(np.argmax(h))
        if h.flat[k] > best:
            best, bt, bv = float(h.flat[k]), s + k // h.shape[1], k % h.shape[1]
    return max(best, 0.0), bt, bv


def _hull(points: Array) -> tuple[Array, IntArray]:
    """Vertices and triangles of the convex hull of ``points (n, 3)``; a flat set gets its
    polygon (2-D hull in its best plane, fan-triangulated). On nearly flat sets, points the hull
    computation left outside (qhull's precision, a flat set's thickness) by more than
    :data:`_HULL_SLACK` of its size are added to the vertices, so the hull of the returned
    vertices contains every point (qhull's vertices of a full-dimensional set do, to ~1e-13)."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.unique(points, axis=0)
    centred = pts - pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    slack = _HULL_SLACK * max(float(sv[0]) if sv.size else 0.0, 1e-300)
    if pts.shape[0] >= 4 and sv.size == 3 and sv[2] > 1e-9 * sv[0]:
        try:
            h = ConvexHull(pts)
            remap = np.full(pts.shape[0], -1, dtype=np.int64)
            remap[h.vertices] = np.arange(h.vertices.size)
            out = np.zeros(pts.shape[0], dtype=bool)
            if sv[2] < 1e-6 * sv[0]:                      # nearly flat: qhull may drop points by its precision
                out = (pts @ h.equations[:, :3].T + h.equations[:, 3]).max(axis=1) > slack
                out[h.vertices] = False
            return np.concatenate([pts[h.vertices], pts[out]]), remap[h.simplices].astype(np.int64)
        except QhullError:
            pass                                          # nearly flat: its polygon below
    if pts.shape[0] < 3:
        return pts, np.zeros((0, 3), dtype=np.int64)
    uv = centred @ vt[:2].T
    try:
        h2 = ConvexHull(uv)
        ring = h2.vertices                                # counter-clockwise order
        out = (uv @ h2.equations[:, :2].T + h2.equations[:, 2]).max(axis=1) > slack
    except QhullError:
        ring = np.argsort(np.arctan2(uv[:, 1], uv[:, 0]), kind="stable")
        out = np.zeros(pts.shape[0], dtype=bool)
    if sv.size == 3:
        out |= np.abs(centred @ vt[2]) > slack            # off the plane of the polygon
    out[ring] = False
    fan = np.stack([np.zeros(ring.size - 2, dtype=np.int64), np.arange(1, ring.size - 1, dtype=np.int64),
                    np.arange(2, ring.size, dtype=np.int64)], axis=1)
    return np.concatenate([pts[ring], pts[out]]), fan
