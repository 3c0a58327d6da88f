"""Isotropic simulation meshes that conform to a parameter mesh.

Iben & O'Brien 2009, §1: "This triangulation can be arbitrary, although our results are
better if … the size and aspect ratio of the triangles do not vary too drastically".
Cracks follow the crack plane (§4.3) but are snapped onto nearby edges (θ₁, Fig. 10) and
always run from vertex to vertex, so a mesh whose edges prefer some directions (a grid,
or its longest-edge bisection, which keeps the grid's 0°/45°/90° edges) shows through
the crack pattern.  :func:`isotropic_mesh` makes a mesh S without preferred directions:
blue-noise vertices, Delaunay triangles, edge lengths close to a target, while keeping
the exact parameterisation the baker needs — every S face lies inside one face of the
parameter mesh L (``face_param``) and every S corner carries its barycentric coordinates
in that face (``corner_bary``), as :class:`sim.mesh.CrackMesh` expects.

Approach (per L face, all faces independent except for their shared edges):

1. every L edge is split into ``round(length / h)`` equal segments (at least one); both
   faces on an edge use the same points, so S is conforming and watertight where L is,
   and S's chart seams are L's;
2. the interior of each face is filled from one periodic blue-noise tile (uniform random
   points relaxed by a few repulsion steps on the unit torus, made once per process),
   scaled to the density of an equilateral mesh of edge ``h`` and placed with a random
   rotation and offset per face, keeping points at least ``EDGE_MARGIN · h`` from the
   face's edges;
3. each face's points are triangulated by Delaunay in the face's own isometric 2-D
   coordinates.  The face is convex and every boundary point lies on its hull, so the
   Delaunay triangulation is a triangulation of exactly that polygon: no constraint
   handling is needed, and conformity is checked.

Barycentric coordinates are computed first and positions from them, so
``positions[faces[i, k]] == corner_bary[i, k] @ L_positions[L_faces[face_param[i]]]`` to
rounding.  ``corner_xy`` gives each L face its own flattening (e.g. an unrolled cylinder
or a flat torus) instead of the flattening of its 3-D triangle.

Alternatives considered: longest-edge bisection (the previous refinement: conforming and
exact, but it keeps the parent's directions); jittered grids (keep the grid's directions
at any jitter that leaves good triangles); isotropic remeshing by split/collapse/flip/
smooth (iterative and sequential, slower, and smoothing must be kept inside L's faces);
constrained Delaunay of whole charts (would need a constrained triangulator; Shewchuk's
Triangle has a non-commercial licence).  What remains of L in S is its edges: a share of
about ``(L's edge length) / (S's edge length)`` of S's edges lies on them, so L should
be coarse where it is flat (the built-in plane is two triangles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .chunks import CHUNK_FACES

EDGE_MARGIN = 0.55  #: interior points keep this × h from the face's edges (then Delaunay
#: joins them to the edge points at about the target length)
TILE_POINTS = 4096  #: points of the periodic blue-noise tile
TILE_ITERATIONS = 12  #: repulsion steps: enough for good angles (1st percentile ≈ 27°),
#: few enough to stay amorphous (no crystalline grains whose rows cracks could follow)
TILE_BUCKETS = 32  #: bucket grid over the tile (window queries)
AREA_TOL = 1e-12  #: Delaunay triangles below this × h² are the hull's collinear slivers
MAX_FACES = 5_000_000  #: refuse meshes larger than this (target_edge too small?)
ROW_BAND = 4.0  #: within an L face, points and triangles are numbered along rows this × h
#: high, by x within a row (the blue-noise tile and qhull list them in random order) …
ROW_ORDER_FACES = 2 * CHUNK_FACES  #: … on meshes of about this many faces or more: the
#: size from which the simulation runs on face chunks (smaller meshes, every preset's
#: default tier, keep the numbering their crack patterns were tuned and tested on)


@dataclass(frozen=True, eq=False)
class IsoMesh:
    """An isotropic mesh S conforming to a parameter mesh L.

    Attributes
    ----------
    positions : (n, 3) float64 — S vertex positions (on L).
    faces : (m, 3) int64 — S triangles, counter-clockwise like their L face.
    face_param : (m,) int64 — the L face containing each S face.
    corner_bary : (m, 3, 3) float64 — barycentric coordinates of each S corner in its L
        face: ``positions[faces[i, k]] = corner_bary[i, k] @ Lp[Lf[face_param[i]]]``.
    vertex_l : (n,) int64 — the L vertex each S vertex coincides with, −1 for new ones.
    target_edge : float — the requested edge length h (mesh units).
    """

    positions: np.ndarray
    faces: np.ndarray
    face_param: np.ndarray
    corner_bary: np.ndarray
    vertex_l: np.ndarray
    target_edge: float


@lru_cache(maxsize=1)
def blue_noise_tile() -> np.ndarray:
    """(TILE_POINTS, 2) float64 points on the unit torus [0, 1)², blue noise.

    Uniform random points (fixed seed) relaxed by ``TILE_ITERATIONS`` steps in which
    every pair closer than the spacing ``d0`` of a triangular lattice of the same density
    is pushed apart by a quarter of the overlap.  Deterministic; cached per process.
    """
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(20091101)
    p = rng.random((TILE_POINTS, 2))
    d0 = math.sqrt(2.0 / (math.sqrt(3.0) * TILE_POINTS))
    for _ in range(TILE_ITERATIONS):
        pairs = cKDTree(p, boxsize=1.0).query_pairs(d0, output_type="ndarray")
        v = p[pairs[:, 0]] - p[pairs[:, 1]]
        v -= np.round(v)  # shortest periodic offset
        d = np.linalg.norm(v, axis=1)
        w = (0.25 * (d0 - d) / np.maximum(d, 1e-300))[:, None] * v
        dp = np.zeros_like(p)
        np.add.at(dp, pairs[:, 0], w)
        np.add.at(dp, pairs[:, 1], -w)
        p = (p + dp) % 1.0
    p.setflags(write=False)
    return p


def _flatten(P: np.ndarray, F: np.ndarray) -> np.ndarray:
    """(m, 3, 2) isometric 2-D coordinates of each face's corners (corner 0 at the
    origin, corner 1 on +x, corner 2 above)."""
    a, b, c = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    e1 = b - a
    l1 = np.linalg.norm(e1, axis=1)
    u = e1 / l1[:, None]
    d = c - a
    x2 = np.einsum("ij,ij->i", d, u)
    y2 = np.linalg.norm(d - x2[:, None] * u, axis=1)
    out = np.zeros((F.shape[0], 3, 2))
    out[:, 1, 0] = l1
    out[:, 2, 0] = x2
    out[:, 2, 1] = y2
    return out


def isotropic_mesh(L_positions, L_faces, target_edge: float, *, corner_xy=None,
                   seed: int = 0, max_faces: int = MAX_FACES) -> IsoMesh:
    """An isotropic triangle mesh S of edge length ≈ ``target_edge`` conforming to L.

    Parameters
    ----------
    L_positions : (N, 3) array_like of float — the parameter mesh's vertices (mesh units).
    L_faces : (M, 3) array_like of int — its triangles (non-degenerate, any orientation
        that ``corner_xy`` agrees with).
    target_edge : float — the edge length h of S (mesh units, > 0).  S has about the
        triangle count of an equilateral mesh of edge h over L's area; its mean edge is
        within a few per cent of h.
    corner_xy : (M, 3, 2) array_like of float, optional — isometric 2-D coordinates of
        each face's corners (counter-clockwise, mesh units) to mesh in, e.g. the unrolled
        coordinates of a cylinder; default: each 3-D triangle flattened.  Shared edges
        must have equal lengths in the faces that share them.
    seed : int — seed of the per-face placement of the blue-noise tile (deterministic).
    max_faces : int — raise instead of making more faces than about this.

    Returns
    -------
    IsoMesh — positions, faces (counter-clockwise like their L face), face_param,
    corner_bary, vertex_l (see the module docstring for how it is made).

    Raises
    ------
    ValueError
        Bad shapes or values, degenerate L faces, or too many faces.
    """
    from scipy.spatial import Delaunay

    P = np.ascontiguousarray(L_positions, dtype=np.float64)
    F = np.ascontiguousarray(L_faces, dtype=np.int64)
    if P.ndim != 2 or P.shape[1] != 3 or not np.all(np.isfinite(P)):
        raise ValueError(f"L_positions: expected a finite (N, 3) float array, got shape {P.shape}")
    if F.ndim != 2 or F.shape[1] != 3 or F.shape[0] == 0:
        raise ValueError(f"L_faces: expected an (M, 3) int array with M ≥ 1, got {F.shape}")
    if F.min() < 0 or F.max() >= P.shape[0]:
        raise ValueError(f"L_faces: expected vertex indices in [0, {P.shape[0]}), "
                         f"got [{F.min()}, {F.max()}]")
    h = float(target_edge)
    if not (h > 0 and math.isfinite(h)):
        raise ValueError(f"target_edge: expected a positive length, got {target_edge!r}")
    M = F.shape[0]
    xy = _flatten(P, F) if corner_xy is None else np.array(corner_xy, dtype=np.float64)
    if xy.shape != (M, 3, 2) or not np.all(np.isfinite(xy)):
        raise ValueError(f"corner_xy: expected finite coordinates of shape ({M}, 3, 2), "
                         f"got {xy.shape}")
    e1, e2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    area2 = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    scale = float(np.abs(xy).max()) or 1.0
    bad = np.nonzero(area2 <= 1e-12 * scale * scale)[0]
    if bad.size:
        raise ValueError(f"L_faces: expected non-degenerate, counter-clockwise triangles, "
                         f"{bad.size} are not (first: face {bad[0]})")
    density = 2.0 / (math.sqrt(3.0) * h * h)  # vertices per unit area, equilateral mesh
    estimate = int(np.ceil(0.5 * area2.sum() * 2.0 * density))
    if estimate > max_faces:
        raise ValueError(f"target_edge: {h:g} would make about {estimate} faces, more than "
                         f"max_faces={max_faces}; expected a larger target_edge")

    # -- L's vertices and edges, each edge split into equal segments
    n = P.shape[0]
    used = np.zeros(n, bool)
    used[F.ravel()] = True
    corner_id = np.cumsum(used) - 1  # L vertex → S vertex
    n_corner = int(used.sum())
    a, b = F, np.roll(F, -1, axis=1)  # edge k of a face runs corner k → k + 1
    key = np.minimum(a, b) * n + np.maximum(a, b)
    uniq, first, inv = np.unique(key.ravel(), return_index=True, return_inverse=True)
    inv = inv.reshape(M, 3)
    lengths = np.linalg.norm(np.roll(xy, -1, axis=1) - xy, axis=2).ravel()[first]
    inner = np.maximum(1, np.rint(lengths / h).astype(np.int64)) - 1  # points inside
    edge_start = n_corner + np.concatenate([[0], np.cumsum(inner)[:-1]])
    n_edge = int(inner.sum())
    lo, hi = uniq // n, uniq % n  # an edge's points run from its lower vertex id up

    # -- every face's boundary polygon: corner k, then the points of edge k → k + 1
    m_fk = inner[inv]  # (M, 3)
    cnt = (1 + m_fk).ravel()
    fk = np.repeat(np.arange(3 * M), cnt)
    j = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)  # 0: the corner
    bf, bk = fk // 3, fk % 3
    m = m_fk.ravel()[fk]
    e = inv.ravel()[fk]
    forward = F[bf, bk] == lo[e]
    s = j / (m + 1.0)
    b_ids = np.where(j == 0, corner_id[F[bf, bk]],
                     edge_start[e] + np.where(forward, j - 1, m - j))
    b_bary = np.zeros((bf.size, 3))
    b_bary[np.arange(bf.size), bk] = 1.0 - s
    b_bary[np.arange(bf.size), (bk + 1) % 3] += s
    nb = np.bincount(bf, minlength=M)

    # -- interior points from the blue-noise tile, per face
    q_face, q_xy = _interior_points(xy, h, density, seed)
    # Large meshes are numbered along rows, not in the tile's random order: a triangle's
    # corners then lie close in memory, and the simulation's face chunks (sim.chunks) are
    # bands sharing few nodes — on a two-triangle square at 304k triangles 4.3 % of the
    # nodes instead of 73 %, and the mud run 2.8× faster on two cores.
    by_rows = estimate >= ROW_ORDER_FACES
    if by_rows:
        o = np.lexsort((q_xy[:, 0], np.floor(q_xy[:, 1] / (ROW_BAND * h)), q_face))
        q_face, q_xy = q_face[o], q_xy[o]
    T = np.stack([xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]], axis=2)  # (M, 2, 2)
    st = np.einsum("kij,kj->ki", np.linalg.inv(T)[q_face], q_xy - xy[q_face, 0])
    q_bary = np.column_stack([1.0 - st.sum(axis=1), st])
    nq = np.bincount(q_face, minlength=M)
    q_ids = n_corner + n_edge + np.arange(q_face.size)

    # -- all points per face (boundary first), triangulated
    pf = np.concatenate([bf, q_face])
    order = np.argsort(pf, kind="stable")
    pf = pf[order]
    p_ids = np.concatenate([b_ids, q_ids])[order]
    p_bary = np.concatenate([b_bary, q_bary])[order]
    ptr = np.concatenate([[0], np.cumsum(nb + nq)])
    tri = _triangulate_all(p_bary, pf, ptr, nb, xy, h, by_rows)
    faces = p_ids[tri]
    corner_bary = p_bary[tri]
    face_param = pf[tri[:, 0]]

    # -- positions from barycentric coordinates (exact parameterisation)
    pos = np.empty((n_corner + n_edge + q_face.size, 3))
    corners = np.nonzero(used)[0]
    pos[:n_corner] = P[corners]
    if n_edge:
        te = inner > 0
        c = inner[te]
        t = (np.arange(c.sum()) - np.repeat(np.cumsum(c) - c, c) + 1.0) / np.repeat(c + 1.0, c)
        pos[n_corner:n_corner + n_edge] = ((1.0 - t)[:, None] * P[np.repeat(lo[te], c)]
                                          + t[:, None] * P[np.repeat(hi[te], c)])
    pos[n_corner + n_edge:] = np.einsum("kj,kjd->kd", q_bary, P[F[q_face]])
    vertex_l = np.full(pos.shape[0], -1, np.int64)
    vertex_l[:n_corner] = corners
    return IsoMesh(positions=pos, faces=faces, face_param=face_param,
                   corner_bary=corner_bary, vertex_l=vertex_l, target_edge=h)


def _interior_points(xy: np.ndarray, h: float, density: float, seed: int
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Blue-noise points inside every face, at least ``EDGE_MARGIN · h`` from its edges.

    The tile (scaled to ``density`` points per unit area) is placed on each face with its
    own random rotation and offset.  Returns (k,) face indices (ascending) and (k, 2)
    points in each face's 2-D coordinates.
    """
    tile = blue_noise_tile()
    B = TILE_BUCKETS
    cell = np.minimum((tile * B).astype(np.int64), B - 1)
    bkey = cell[:, 0] * B + cell[:, 1]
    border = np.argsort(bkey, kind="stable")
    bptr = np.searchsorted(bkey[border], np.arange(B * B + 1))
    M = xy.shape[0]
    period = math.sqrt(TILE_POINTS / density)  # tile side in mesh units
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0.0, 2.0 * math.pi, M)
    off = rng.uniform(0.0, period, (M, 2))
    c, s = np.cos(ang), np.sin(ang)
    R = np.stack([np.stack([c, -s], 1), np.stack([s, c], 1)], 1)  # (M, 2, 2) tile → face
    t = np.einsum("mki,mij->mkj", xy - off[:, None], R) / period  # corners in tile units
    b0 = np.floor(t.min(axis=1) * B).astype(np.int64)
    b1 = np.floor(t.max(axis=1) * B).astype(np.int64)
    nx, ny = b1[:, 0] - b0[:, 0] + 1, b1[:, 1] - b0[:, 1] + 1
    nbk = nx * ny
    # every (face, bucket) pair, then every tile point in those buckets
    pf = np.repeat(np.arange(M), nbk)
    r = np.arange(nbk.sum()) - np.repeat(np.cumsum(nbk) - nbk, nbk)
    ii = b0[pf, 0] + r // ny[pf]
    jj = b0[pf, 1] + r % ny[pf]
    key = (ii % B) * B + (jj % B)
    cnt = bptr[key + 1] - bptr[key]
    sel = np.repeat(np.arange(key.size), cnt)
    idx = border[bptr[key][sel] + np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)]
    face = pf[sel]
    u = tile[idx] + np.column_stack([np.floor_divide(ii, B), np.floor_divide(jj, B)])[sel]
    q = np.einsum("kij,kj->ki", R[face], u * period) + off[face]
    keep = np.ones(q.shape[0], bool)
    for k in range(3):
        a = xy[face, k]
        d = xy[face, (k + 1) % 3] - a
        nrm = np.column_stack([-d[:, 1], d[:, 0]]) / np.linalg.norm(d, axis=1)[:, None]
        keep &= np.einsum("ij,ij->i", q - a, nrm) >= EDGE_MARGIN * h  # inward (ccw)
    return face[keep], q[keep]


def _triangulate_all(bary: np.ndarray, pf: np.ndarray, ptr: np.ndarray, nb: np.ndarray,
                     xy: np.ndarray, h: float, by_rows: bool = False) -> np.ndarray:
    """Delaunay triangles of every face's points, as (k, 3) indices into the point rows,
    by face (and with ``by_rows``, along rows of ``ROW_BAND · h`` within a face).

    Rows ``ptr[f]:ptr[f + 1]`` are face f's points, its boundary polygon first (``nb[f]``
    points, in order).  All faces are triangulated by one Delaunay call, each face's
    points moved to its own cell of a grid whose spacing is three face diameters: the
    triangles with all three corners in one face are then that face's own Delaunay
    triangulation (their circumcircles hold no other face's points), the others bridge
    the gaps and are dropped.  Faces whose result does not conform to their polygon
    (a circumcircle reached into another cell, or collinear points on the hull made
    qhull drop one) are triangulated alone.
    """
    from scipy.spatial import Delaunay

    M = xy.shape[0]
    loc = np.einsum("kj,kjd->kd", bary, xy[pf])
    ext = xy.max(axis=1) - xy.min(axis=1)
    D = 3.0 * float(np.linalg.norm(ext, axis=1).max())
    g = int(math.ceil(math.sqrt(M)))
    cell = np.column_stack([np.arange(M) % g, np.arange(M) // g]) * D - xy.min(axis=1)
    tri = Delaunay(loc + cell[pf]).simplices.astype(np.int64)
    tri = tri[(pf[tri[:, 0]] == pf[tri[:, 1]]) & (pf[tri[:, 0]] == pf[tri[:, 2]])]
    tri = _oriented(tri, loc, h)
    bad = _nonconforming(tri, pf, ptr, nb, M)
    if bad.size:
        keep = ~np.isin(pf[tri[:, 0]], bad)
        redo = [tri[keep]]
        for f in bad.tolist():
            rows = np.arange(ptr[f], ptr[f + 1])
            t = rows[Delaunay(loc[rows]).simplices.astype(np.int64)]
            redo.append(_oriented(t, loc, h))
        tri = np.concatenate(redo)
        if _nonconforming(tri, pf, ptr, nb, M).size:
            raise RuntimeError("isotropic_mesh: a face's triangulation does not conform to "
                               "its edges (numerical degeneracy)")  # pragma: no cover
    if not by_rows:
        return tri[np.argsort(pf[tri[:, 0]], kind="stable")]
    c = loc[tri].mean(axis=1)  # by face, then along rows (see ROW_BAND)
    return tri[np.lexsort((c[:, 0], np.floor(c[:, 1] / (ROW_BAND * h)), pf[tri[:, 0]]))]


def _oriented(tri: np.ndarray, loc: np.ndarray, h: float) -> np.ndarray:
    """Drop zero-area triangles (collinear hull points) and make the rest ccw."""
    p = loc[tri]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    keep = np.abs(cross) > 2.0 * AREA_TOL * h * h
    tri, cross = tri[keep], cross[keep]
    tri[cross < 0] = tri[cross < 0][:, [0, 2, 1]]
    return tri


def _nonconforming(tri: np.ndarray, pf: np.ndarray, ptr: np.ndarray, nb: np.ndarray,
                   M: int) -> np.ndarray:
    """Faces whose triangles do not form a triangulation of their polygon: the edges used
    once must be exactly the polygon's, no edge used more than twice, every point used."""
    n = pf.size
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    k = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
    u, c = np.unique(k, return_counts=True)
    r = np.arange(n)
    is_b = r < (ptr[pf] + nb[pf])
    nxt = np.where(r + 1 < ptr[pf] + nb[pf], r + 1, ptr[pf])  # next polygon point
    ring = (np.minimum(r, nxt) * n + np.maximum(r, nxt))[is_b]
    odd = np.setxor1d(u[c == 1], ring)
    bad = [pf[odd // n], pf[u[c > 2] // n]]
    bad.append(pf[np.bincount(tri.ravel(), minlength=n) == 0])
    return np.unique(np.concatenate(bad))
