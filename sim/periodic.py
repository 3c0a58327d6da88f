"""A periodic simulation domain: the flat torus [0, Lx) × [0, Ly) (tileable materials).

A tile's opposite edges are identified, so the surface has no boundary at all and a
crack that reaches the right edge goes on from the left: nothing in the simulation knows
where the tile's border is.  Iben & O'Brien 2009 simulate on arbitrary meshes (§1); a
flat torus is one more closed surface, except that it cannot be embedded in 3-D with
flat metric, so positions are stored *wrapped* into the fundamental cell and every edge
vector is taken with the **minimum image** ``d ← d − L·round(d / L)`` (:func:`min_image`).
That is exact as long as every edge and face is shorter than half the period, which
:func:`periodic_mesh` guarantees (it refuses fewer than 10 edge lengths per period).

Where positions become geometry, the simulation goes through the helpers here when
``CrackMesh.period`` is set (a no-op otherwise, so non-periodic results are unchanged):
element data (``sim.geometry.update_elements`` with ``period``), crack insertion (the
fan of a node is unwrapped around the node), split points (wrapped back into the cell),
finishing, the post-processing of ``sim.post`` and the statistics of ``sim.network``.
Relaxation and separation (Eqs. 1–9, 3) see only the element data, so they need nothing.

The mesh (:func:`periodic_mesh`): blue-noise points on the torus (uniform random points
relaxed by a few repulsion steps with periodic distances, the recipe of
``sim.isomesh.blue_noise_tile``), triangulated by one Delaunay call (scipy/qhull) on the
points plus their periodic copies within a margin of the cell; the triangles whose
centroid lies in the half-open cell are the periodic Delaunay triangulation, mapped back
to the original indices.  Unlike ``sim.isomesh`` (which conforms to a parameter mesh's
edges) no line of the mesh is straight: the tile's border is not an edge of the mesh, so
it leaves no trace in the pattern (a torus made of a parameter mesh would keep its
border and diagonal as mesh lines).

The parameterisation (what a face crossing the border means): the parameter mesh is the
cell as two triangles, ``(0,0) (Lx,0) (Lx,Ly)`` and ``(0,0) (Lx,Ly) (0,Ly)``
(:func:`cell_parameter_mesh`).  Each face is unwrapped (its corners made contiguous,
relative to corner 0) and translated by whole periods so that its centroid lies in the
cell; ``face_param`` is the cell triangle holding that centroid and ``corner_bary`` are
the barycentric coordinates of the unwrapped corners in it.  The map is affine on the
whole plane, so ``corner_bary @ L[face_param]`` is exactly the unwrapped corner and its
wrap the stored position; coordinates of corners of faces crossing the cell's diagonal
or border lie slightly outside [0, 1] (by at most about one face diameter over the
triangle's height).  Tile UVs are ``unwrapped / (Lx, Ly)``: a rasteriser draws each face
with its periodic copies (:func:`unwrapped_face_corners`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

MIN_EDGES_PER_PERIOD = 10.0  #: the period must be ≥ this × the edge length (the longest
#: Delaunay edge, ~2.6 h, then stays under CrackMesh's limit of a third of the period)
RELAX_ITERATIONS = 12  #: repulsion steps of the blue noise (as sim.isomesh's tile)
MARGIN_EDGES = 3.0  #: periodic copies within this × h of the cell enter the Delaunay call
#: (blue noise has circumradii about h; a margin that proves too small is retried in full)


# ---------------------------------------------------------------- minimum image

def as_period(period) -> np.ndarray | None:
    """``period`` as a (2,) float64 array of positive finite lengths, or None."""
    if period is None:
        return None
    p = np.asarray(period, dtype=np.float64).reshape(-1)
    if p.shape != (2,) or not np.all(np.isfinite(p)) or np.any(p <= 0):
        raise ValueError(f"period: expected (Lx, Ly) with positive lengths, got {period!r}")
    return p


def _period_fast(period) -> np.ndarray:
    """``as_period`` without re-checking an already checked (2,) float64 array (these
    helpers run per vertex in crack insertion)."""
    if isinstance(period, np.ndarray) and period.shape == (2,) and period.dtype == np.float64:
        return period
    return as_period(period)


def min_image(d, period) -> np.ndarray:
    """Offsets ``d`` (…, 2 or 3) with x and y reduced to the minimum image
    ``d − L·round(d / L)`` (components in [−L/2, L/2]); ``d`` itself when period is None."""
    d = np.asarray(d, dtype=np.float64)
    if period is None:
        return d
    L = _period_fast(period)
    out = d.copy()
    out[..., :2] -= L * np.round(out[..., :2] / L)
    return out


def wrap(p, period) -> np.ndarray:
    """Points ``p`` (…, 2 or 3) with x, y wrapped into [0, Lx) × [0, Ly)."""
    p = np.asarray(p, dtype=np.float64)
    if period is None:
        return p
    L = _period_fast(period)
    out = p.copy()
    xy = np.mod(out[..., :2], L)
    out[..., :2] = np.where(xy >= L, xy - L, xy)  # mod can round up to L itself
    return out


def offset(positions: np.ndarray, a, b, period) -> np.ndarray:
    """Minimum-image edge vectors ``p_b − p_a`` (broadcast over index arrays a, b)."""
    return min_image(positions[b] - positions[a], period)


def unwrapped_face_corners(positions, faces, period) -> np.ndarray:
    """(M, 3, 3) each face's corner positions made contiguous: corner 0 as stored,
    corners 1 and 2 at corner 0 plus their minimum-image offsets.

    With ``period`` None this is ``positions[faces]``.  For a periodic surface (cracked,
    widened and curled positions alike, as long as every face stays under half a period)
    a rasteriser draws each face at this position and at its copies shifted by
    ``(i·Lx, j·Ly)``, i, j ∈ {−1, 0, 1}, so that faces crossing the border fill both sides.
    """
    P = np.asarray(positions, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    c = P[F]
    if period is None:
        return c
    c[:, 1:] = c[:, :1] + min_image(c[:, 1:] - c[:, :1], period)
    return c


def face_cross(positions, faces, period) -> np.ndarray:
    """(M, 3) ``(p1 − p0) × (p2 − p0)`` with minimum-image edges (twice the area times
    the unit normal)."""
    c = unwrapped_face_corners(positions, faces, period)
    return np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])


def face_centroids(positions, faces, period) -> np.ndarray:
    """(M, 3) centroids of the unwrapped faces, wrapped into the cell."""
    return wrap(unwrapped_face_corners(positions, faces, period).mean(axis=1), period)


def midpoints(positions, pairs, period) -> np.ndarray:
    """(E, 3) midpoints of vertex pairs (E, 2): ``p_a + ½ (p_b − p_a)`` with the minimum
    image (not wrapped: differences of midpoints go through :func:`min_image` anyway)."""
    P = np.asarray(positions, dtype=np.float64)
    a, b = pairs[:, 0], pairs[:, 1]
    return P[a] + 0.5 * min_image(P[b] - P[a], period)


# ---------------------------------------------------------------- the mesh

def cell_parameter_mesh(period) -> tuple[np.ndarray, np.ndarray]:
    """The periodic cell as a parameter mesh: (4, 3) corners and (2, 3) ccw triangles."""
    Lx, Ly = as_period(period)
    P = np.array([[0.0, 0.0, 0.0], [Lx, 0.0, 0.0], [Lx, Ly, 0.0], [0.0, Ly, 0.0]])
    return P, np.array([[0, 1, 2], [0, 2, 3]], np.int64)


def parameterise(positions, faces, period) -> tuple[np.ndarray, np.ndarray]:
    """(face_param (M,), corner_bary (M, 3, 3)) of faces on the torus in the cell's two
    triangles (module docstring): the unwrapped face moved by whole periods so that its
    centroid is in the cell, its corners' barycentric coordinates in the triangle that
    holds the centroid."""
    L = as_period(period)
    c = unwrapped_face_corners(positions, faces, L)
    cen = c[:, :, :2].mean(axis=1)
    c[:, :, :2] -= (L * np.floor(cen / L))[:, None, :]
    cen = c[:, :, :2].mean(axis=1) / L
    upper = cen[:, 1] > cen[:, 0]  # above the diagonal (0,0)–(Lx,Ly): triangle 1
    Pp, Fp = cell_parameter_mesh(L)
    fp = upper.astype(np.int64)
    T = Pp[Fp[fp]][:, :, :2]  # (M, 3, 2)
    A = np.stack([T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]], axis=2)  # (M, 2, 2)
    st = np.einsum("mij,mkj->mki", np.linalg.inv(A), c[:, :, :2] - T[:, None, 0])
    bary = np.concatenate([1.0 - st.sum(axis=2, keepdims=True), st], axis=2)
    return fp, bary


def blue_noise_torus(n: int, period, rng: np.random.Generator,
                     iterations: int = RELAX_ITERATIONS) -> np.ndarray:
    """(n, 2) blue-noise points on the torus [0, Lx) × [0, Ly).

    Uniform random points relaxed by ``iterations`` steps in which every pair closer than
    the spacing ``d0`` of a triangular lattice of the same density is pushed apart by a
    quarter of the overlap (periodic distances) — amorphous, good angles, no grains.
    The steps run in a numba kernel over a periodic bucket grid of cell ≥ d0 (at least
    3 × 3 buckets, which the 10-edges-per-period rule guarantees).
    """
    L = as_period(period)
    d0 = math.sqrt(2.0 * L[0] * L[1] / (math.sqrt(3.0) * n))
    p = wrap(rng.random((n, 2)) * L, L)
    gx, gy = int(L[0] // d0), int(L[1] // d0)
    if gx < 3 or gy < 3:
        raise ValueError(f"blue_noise_torus: expected at least 3 point spacings per period, "
                         f"got {n} points on {tuple(float(x) for x in L)}")
    _repel(p, L, d0, gx, gy, int(iterations))
    return p


@nb.njit(cache=True)
def _repel(p, L, d0, gx, gy, iterations):
    """In place: ``iterations`` repulsion steps (see :func:`blue_noise_torus`)."""
    n = p.shape[0]
    cx, cy = L[0] / gx, L[1] / gy
    cell = np.empty(n, np.int64)
    start = np.empty(gx * gy + 1, np.int64)
    dp = np.empty((n, 2))
    for _ in range(iterations):
        for i in range(n):
            a = min(int(p[i, 0] / cx), gx - 1)
            b = min(int(p[i, 1] / cy), gy - 1)
            cell[i] = a * gy + b
        order = np.argsort(cell, kind="mergesort")
        start[:] = 0
        for i in range(n):
            start[cell[i] + 1] += 1
        for c in range(gx * gy):
            start[c + 1] += start[c]
        dp[:] = 0.0
        for i in range(n):
            a, b = cell[i] // gy, cell[i] % gy
            for da in range(-1, 2):
                for db in range(-1, 2):
                    c = ((a + da) % gx) * gy + (b + db) % gy
                    for t in range(start[c], start[c + 1]):
                        j = order[t]
                        if j <= i:
                            continue
                        vx = p[i, 0] - p[j, 0]
                        vy = p[i, 1] - p[j, 1]
                        vx -= L[0] * np.round(vx / L[0])
                        vy -= L[1] * np.round(vy / L[1])
                        d = math.sqrt(vx * vx + vy * vy)
                        if d >= d0:
                            continue
                        w = 0.25 * (d0 - d) / max(d, 1e-300)
                        dp[i, 0] += w * vx
                        dp[i, 1] += w * vy
                        dp[j, 0] -= w * vx
                        dp[j, 1] -= w * vy
        for i in range(n):
            for k in range(2):
                x = (p[i, k] + dp[i, k]) % L[k]
                p[i, k] = x - L[k] if x >= L[k] else x


def periodic_delaunay(points, period, margin: float) -> np.ndarray:
    """(2n, 3) ccw triangles (indices into ``points``) of the periodic Delaunay
    triangulation of points (n, 2) on the torus.

    One Delaunay call on the points and their copies within ``margin`` of the cell (all
    eight neighbours when the margin reaches half a period); a triangle is kept when its
    centroid lies in the half-open cell, so each periodic triangle appears once.  The
    result is checked to be a closed oriented manifold with F = 2V (Euler characteristic
    0); if the margin was too small it is retried with all copies.
    """
    from scipy.spatial import Delaunay

    P = np.asarray(points, dtype=np.float64)
    L = as_period(period)
    n = P.shape[0]
    for full in (False, True):
        ids, pts = [np.arange(n)], [P]
        for i in (-1, 0, 1):
            for j in (-1, 0, 1):
                if i == j == 0:
                    continue
                q = P + L * (i, j)
                if full:
                    sel = np.ones(n, bool)
                else:
                    sel = ((q[:, 0] > -margin) & (q[:, 0] < L[0] + margin)
                           & (q[:, 1] > -margin) & (q[:, 1] < L[1] + margin))
                ids.append(np.nonzero(sel)[0])
                pts.append(q[sel])
        X, idx = np.concatenate(pts), np.concatenate(ids)
        tri = Delaunay(X).simplices.astype(np.int64)
        cen = X[tri].mean(axis=1)
        keep = (cen[:, 0] >= 0) & (cen[:, 0] < L[0]) & (cen[:, 1] >= 0) & (cen[:, 1] < L[1])
        tri = tri[keep]
        p = X[tri]
        cross = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                 - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
        tri[cross < 0] = tri[cross < 0][:, [0, 2, 1]]
        faces = idx[tri]
        if is_closed_torus(faces, n):
            return faces
    raise RuntimeError("periodic_delaunay: the triangulation is not a closed torus "
                       "(degenerate point set)")  # pragma: no cover


def is_closed_torus(faces: np.ndarray, n_vertices: int) -> bool:
    """True when ``faces`` form a closed, consistently oriented manifold with every
    vertex used and Euler characteristic V − E + F = 0."""
    F = np.asarray(faces, np.int64)
    if F.shape[0] == 0 or np.unique(F).size != n_vertices:
        return False
    he = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    key = np.sort(he[:, 0] * n_vertices + he[:, 1])
    if np.any(key[1:] == key[:-1]):  # a directed edge twice: misoriented or > 2 faces
        return False
    rev = he[:, 1] * n_vertices + he[:, 0]
    i = np.minimum(np.searchsorted(key, rev), key.size - 1)
    if not np.all(key[i] == rev):  # a half-edge without its twin: a boundary
        return False
    n_edges = key.size // 2
    return n_vertices - n_edges + F.shape[0] == 0


def edge_for_triangles(period, triangles: int) -> float:
    """The target edge h for which :func:`periodic_mesh` makes about ``triangles``
    triangles on the tile: ``h = √(4 Lx Ly / (√3 T))`` (an equilateral mesh of edge h)."""
    L = as_period(period)
    t = int(triangles)
    if t < 32:
        raise ValueError(f"triangles: expected at least 32, got {triangles!r}")
    return math.sqrt(4.0 * L[0] * L[1] / (math.sqrt(3.0) * t))


def spatial_order(xy: np.ndarray, band: float) -> np.ndarray:
    """(n,) permutation listing points (n, 2) in rows ``band`` high, by x within a row.

    The blue-noise points come in random order, and so would the kernels' reads of a
    face's three vertices: numbered along rows, with the faces sorted by their lowest
    vertex, a face's vertices lie close in memory and one relaxation step of an 80k tile
    costs 30 % less (memory-bound loops)."""
    row = np.floor(xy[:, 1] / band)
    return np.lexsort((xy[:, 0], row))


def periodic_mesh(period, target_edge: float, *, seed: int = 0):
    """An isotropic mesh of the flat torus [0, Lx) × [0, Ly) with edge length ≈ h.

    Parameters
    ----------
    period : (Lx, Ly) — the tile's size (mesh units).
    target_edge : float — the edge length h (mesh units); the mesh has about the vertex
        count of an equilateral mesh of edge h, ``2 Lx Ly / (√3 h²)`` vertices and twice
        as many triangles.  Each period must be ≥ 10 h (the minimum image is then exact).
    seed : int — seed of the blue-noise points (any seed tiles).

    Returns
    -------
    :class:`sim.isomesh.IsoMesh` — positions (n, 3) wrapped into the cell (z = 0), faces
    (2n, 3) counter-clockwise seen from +z, ``face_param`` / ``corner_bary`` in
    :func:`cell_parameter_mesh` (module docstring), ``vertex_l`` all −1.  Build the
    cracking mesh with :func:`crack_mesh`.
    """
    from .isomesh import IsoMesh

    L = as_period(period)
    h = float(target_edge)
    if not (h > 0 and math.isfinite(h)):
        raise ValueError(f"target_edge: expected a positive length, got {target_edge!r}")
    if L.min() < MIN_EDGES_PER_PERIOD * h:
        raise ValueError(f"target_edge: expected at most period/{MIN_EDGES_PER_PERIOD:g} = "
                         f"{L.min() / MIN_EDGES_PER_PERIOD:g} (the minimum image needs faces "
                         f"far smaller than the tile), got {h:g}")
    n = max(16, int(round(2.0 * L[0] * L[1] / (math.sqrt(3.0) * h * h))))
    rng = np.random.default_rng(seed)
    xy = blue_noise_torus(n, L, rng)
    xy = xy[spatial_order(xy, 4.0 * h)]
    faces = periodic_delaunay(xy, L, MARGIN_EDGES * h)
    faces = faces[np.argsort(faces.min(axis=1), kind="stable")]
    pos = np.column_stack([xy, np.zeros(n)])
    fp, bary = parameterise(pos, faces, L)
    return IsoMesh(positions=pos, faces=faces, face_param=fp, corner_bary=bary,
                   vertex_l=np.full(n, -1, np.int64), target_edge=h)


def crack_mesh(S, period, **kwargs):
    """A :class:`sim.mesh.CrackMesh` on the torus from :func:`periodic_mesh`'s result,
    with its parameterisation in the cell (``kwargs`` go to ``CrackMesh``)."""
    from .mesh import CrackMesh

    Pp, Fp = cell_parameter_mesh(period)
    return CrackMesh(S.positions, S.faces, face_param=S.face_param, corner_bary=S.corner_bary,
                     param_positions=Pp, param_faces=Fp, period=period, **kwargs)


# ---------------------------------------------------------------- the crack graph

def crack_graph(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The crack graph of a (periodic) :class:`sim.SimResult` in tile coordinates.

    Returns
    -------
    points : (P, 3) float64 — crack root vertices, wrapped into the cell.
    edges : (E, 2) int64 — crack edges as indices into ``points`` (the record's order).
    vectors : (E, 3) float64 — each edge's minimum-image vector ``points[b] − points[a]``
        (the segment runs from ``points[a]`` to ``points[a] + vector``, possibly out of
        the cell: the part outside is drawn from the opposite border).

    Statistics of :mod:`sim.network` take ``period=result.period``.
    """
    from . import network

    points, edges = network.crack_graph(result)
    period = getattr(result, "period", None)
    vec = min_image(points[edges[:, 1]] - points[edges[:, 0]], period) if edges.size \
        else np.zeros((0, 3))
    return points, edges, vec
