"""Lifting the simulation mesh S onto the dense input surface, when L was simplified.

S (:func:`sim.isomesh.isotropic_mesh`) lies in L: every S face inside one L face
(``face_param``) with exact barycentric corners (``corner_bary``), the parameterisation
the maps are drawn in.  When L is a simplification of the input, :func:`lift` moves S's
vertices to the exact closest points of the input surface, so the simulation sees the
true shape and the normal and height maps carry the input's detail, while the
parameterisation in L is untouched.
"""

from __future__ import annotations

import numba as nb
import numpy as np

AREA_TOL = 1e-12  #: faces with area ≤ this × size² are degenerate: skipped
LIFT_CHUNK = 16384  #: lift: query points per batch (bounds the candidate-pair memory)
#: closest_points: faces of this many nearest centroids are tried first (module notes)
FAST_CANDIDATES = 12
BVH_LEAF = 4  #: closest_points: faces per leaf of the bounding-volume hierarchy
#: lift: a lifted face whose area projected on its unlifted normal is ≤ this × its
#: unlifted area (collapsed or folded over) keeps its vertices on L
LIFT_MIN_AREA = 0.05
LIFT_GUARD_ROUNDS = 8  #: lift: rounds of putting such faces' vertices back on L


def lift(S, input_positions, input_faces) -> np.ndarray:
    """Move every S vertex to the closest point of the original (dense) input surface.

    Used when L was simplified from the input: S then follows the input's detail while
    keeping its topology and its parameterisation in L (``S.corner_bary`` and
    ``face_param`` are not touched; build the CrackMesh without ``param_positions``).

    Parameters
    ----------
    S : :class:`sim.isomesh.IsoMesh` (or anything with ``positions`` (n, 3)).
    input_positions : (P, 3) array_like of float — the dense input's vertices.
    input_faces : (Q, 3) array_like of int — its triangles.

    Returns
    -------
    (n, 3) float64 — the lifted S positions.  Where lifting would collapse or fold an S
    face (two vertices landing on one sharp input edge or corner), that face's vertices
    stay where they were on L (:data:`LIFT_MIN_AREA`), when ``S`` has ``faces``.
    """
    closest, _, _ = closest_points(S.positions, input_positions, input_faces)
    faces = getattr(S, "faces", None)
    if faces is None:
        return closest
    # At sharp input edges and corners (CAD parts) two S vertices can land on one closest
    # point, collapsing or folding their faces; those vertices stay on L instead.
    base = np.asarray(S.positions, np.float64)
    faces = np.asarray(faces, np.int64)
    n0 = _normals(base, faces)
    for _ in range(LIFT_GUARD_ROUNDS):
        n1 = _normals(closest, faces)
        a0 = np.linalg.norm(n0, axis=1)
        bad = (np.einsum("ij,ij->i", n0, n1) <= LIFT_MIN_AREA * a0 * a0)
        if not bad.any():
            break
        v = np.unique(faces[bad])
        closest[v] = base[v]
    return closest


def shading_normals(points, input_positions, input_faces) -> np.ndarray:
    """The input's interpolated (smooth-shading) normal at the closest input point of
    each query: what the surface looks like at a lifted S vertex, the base of the
    tangent-space bake (docs/baker.md, "normals and tangents").

    The input's vertex normals are area-weighted and shared by vertices at the same
    position (UV seams split vertices, they do not crease the shading); they are
    interpolated with the barycentric coordinates of the closest point in its face.

    Parameters
    ----------
    points : (n, 3) array_like of float — queries (e.g. S's vertices).
    input_positions : (P, 3); input_faces : (Q, 3) — the input mesh.

    Returns
    -------
    (n, 3) float64 unit normals.
    """
    from sim.post import vertex_normals

    V = np.asarray(input_positions, dtype=np.float64)
    Fc = np.asarray(input_faces, dtype=np.int64)
    closest, face, _ = closest_points(points, V, Fc)
    _, group = np.unique(V, axis=0, return_inverse=True)
    vn = vertex_normals(V, Fc, group.ravel())
    T = V[Fc[face]]
    b = barycentric(closest, T[:, 0], T[:, 1], T[:, 2])
    n = np.einsum("nk,nkd->nd", b, vn[Fc[face]])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    # a corner whose normals cancel (a fold): that face's own normal
    fn = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    return np.where(ln > 1e-9, n / np.maximum(ln, 1e-300), fn)


def barycentric(p, a, b, c) -> np.ndarray:
    """(K, 3) barycentric coordinates of points ``p`` in triangles (a, b, c), all (K, 3)
    (of the projection onto the triangle's plane; non-degenerate triangles)."""
    v0, v1, v2 = b - a, c - a, p - a
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-300)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.column_stack([1.0 - v - w, v, w])
def _normals(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(M, 3) face normals × twice the area."""
    p = pos[faces]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def closest_points(points, positions, faces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact closest points of a triangle mesh to query points.

    Parameters
    ----------
    points : (n, 3) array_like of float — queries.
    positions : (P, 3) array_like of float; faces : (Q, 3) array_like of int — the mesh.

    Returns
    -------
    closest : (n, 3) float64 — closest surface point of each query.
    face : (n,) int64 — the face it lies on (the lowest index among equally close ones).
    distance : (n,) float64 — distance from the query to it.

    Notes
    -----
    A fast pass tries the faces of the :data:`FAST_CANDIDATES` nearest centroids (k-d
    tree): where the best of them is closer than the farthest of those centroids minus
    the largest face radius (centroid–corner distance), no other face can be as close and
    the answer is final.  The other queries search a bounding-volume hierarchy of the
    faces (:func:`_bvh_build`, boxes split at the median centroid of their longest axis),
    seeded with the fast pass's best: a box farther than the best so far is skipped, the
    faces of the rest tested exactly (Ericson's Voronoi-region test,
    :func:`closest_point_on_triangles` in scalar form).  Boxes bound slivers far better
    than spheres: among the long slivers of CAD parts the centroid–radius search it
    replaces took ~800 candidate faces per query (cycloidal.ply).  Zero-area faces are
    skipped (their points lie on their neighbours' edges in any usable mesh).
    """
    from scipy.spatial import cKDTree

    q = np.ascontiguousarray(points, dtype=np.float64)
    V = np.ascontiguousarray(positions, dtype=np.float64)
    Fc = np.asarray(faces, dtype=np.int64)
    if q.ndim != 2 or q.shape[1] != 3:
        raise ValueError(f"points: expected an (n, 3) float array, got shape {q.shape}")
    if V.ndim != 2 or V.shape[1] != 3 or Fc.ndim != 2 or Fc.shape[1] != 3 or Fc.shape[0] == 0:
        raise ValueError(f"input mesh: expected (P, 3) positions and (Q, 3) faces, got "
                         f"{V.shape} and {Fc.shape}")
    if Fc.min() < 0 or Fc.max() >= V.shape[0] or not np.all(np.isfinite(V)):
        raise ValueError("input mesh: expected finite positions and face indices in range")
    size = _size(V)
    keep = np.nonzero(_areas(V, Fc) > AREA_TOL * size * size)[0]
    if keep.size == 0:
        raise ValueError("input mesh: expected at least one non-degenerate face")
    T = V[Fc[keep]]  # (Q', 3, 3)
    cen = T.mean(axis=1)
    rad = np.sqrt(((T - cen[:, None, :]) ** 2).sum(axis=2)).max(axis=1)
    slack = 1e-9 * size  # the bound is exact; this covers rounding only

    n = q.shape[0]
    out_p = np.empty((n, 3))
    out_f = np.empty(n, np.int64)
    out_d = np.empty(n)
    k_near = min(FAST_CANDIDATES, cen.shape[0])
    cen_tree = cKDTree(cen)
    r_max = float(rad.max())
    bvh = None  # built when a query needs it
    for s in range(0, n, LIFT_CHUNK):
        qc = q[s:s + LIFT_CHUNK]
        m = qc.shape[0]
        # fast pass: the faces of the k nearest centroids; exact where the best of them is
        # closer than any other face can be (centroid distance − largest radius)
        dk, ik = cen_tree.query(qc, k=k_near)
        dk, ik = dk.reshape(m, k_near), ik.reshape(m, k_near)
        cp, f, d2 = _best_of(qc, np.ascontiguousarray(ik, np.int64), T)
        sure = np.sqrt(d2) < dk[:, -1] - r_max - slack if k_near < cen.shape[0] else \
            np.ones(m, bool)
        out_p[s:s + m], out_f[s:s + m], out_d[s:s + m] = cp, keep[f], np.sqrt(d2)
        rest = np.nonzero(~sure)[0]
        if rest.size == 0:
            continue
        if bvh is None:
            bvh = _bvh_build(T.min(axis=1), T.max(axis=1), BVH_LEAF)
        cp, fb, d2b = _bvh_closest(qc[rest], d2[rest], f[rest], cp[rest], T, slack * slack,
                                   *bvh)
        out_p[s + rest], out_f[s + rest], out_d[s + rest] = cp, keep[fb], np.sqrt(d2b)
    return out_p, out_f, out_d


@nb.njit(cache=True)
def _best_of(qc, cand, T):
    """Closest of each query's candidate faces ``cand`` (m, k) (index into T (Q, 3, 3)),
    the lowest index among equally close: (m, 3) points, (m,) face, (m,) d²; the scalar
    form of :func:`closest_point_on_triangles` (Ericson 2005, §5.1.5)."""
    m, k = cand.shape
    out_p = np.empty((m, 3))
    out_f = np.empty(m, np.int64)
    out_d = np.empty(m)
    for i in range(m):
        best, bf = np.inf, -1
        bx = by = bz = 0.0
        for j in range(k):
            f = cand[i, j]
            x, y, z = _closest_on_triangle(qc[i, 0], qc[i, 1], qc[i, 2], T[f])
            d = (x - qc[i, 0]) ** 2 + (y - qc[i, 1]) ** 2 + (z - qc[i, 2]) ** 2
            if d < best or (d == best and f < bf):
                best, bf, bx, by, bz = d, f, x, y, z
        out_p[i, 0], out_p[i, 1], out_p[i, 2] = bx, by, bz
        out_f[i], out_d[i] = bf, best
    return out_p, out_f, out_d


@nb.njit(cache=True)
def _bvh_build(lo, hi, leaf):
    """A bounding-volume hierarchy of boxes ``lo``, ``hi`` (Q, 3): each node's box split
    at the median centroid along its longest centroid extent, leaves of ≤ ``leaf``
    boxes.  Returns (order (Q,) box indices in leaf order, node boxes nlo, nhi (K, 3),
    first child (K,) (the second is next to it; −1 for a leaf), leaf start and count)."""
    Q = lo.shape[0]
    cen = 0.5 * (lo + hi)
    order = np.arange(Q)
    K = max(2 * Q, 1)
    nlo = np.empty((K, 3))
    nhi = np.empty((K, 3))
    child = np.full(K, -1, np.int64)
    start = np.zeros(K, np.int64)
    count = np.zeros(K, np.int64)
    st_node = np.empty(K, np.int64)
    st_a = np.empty(K, np.int64)
    st_b = np.empty(K, np.int64)
    st_node[0], st_a[0], st_b[0] = 0, 0, Q
    sp, n_nodes = 1, 1
    while sp > 0:
        sp -= 1
        node, a, b = st_node[sp], st_a[sp], st_b[sp]
        for d in range(3):
            nlo[node, d], nhi[node, d] = np.inf, -np.inf
        cmin = np.full(3, np.inf)
        cmax = np.full(3, -np.inf)
        for j in range(a, b):
            i = order[j]
            for d in range(3):
                nlo[node, d] = min(nlo[node, d], lo[i, d])
                nhi[node, d] = max(nhi[node, d], hi[i, d])
                cmin[d] = min(cmin[d], cen[i, d])
                cmax[d] = max(cmax[d], cen[i, d])
        axis = np.argmax(cmax - cmin)
        if b - a <= leaf or cmax[axis] <= cmin[axis]:
            start[node], count[node] = a, b - a
            continue
        sub = order[a:b].copy()
        idx = np.argsort(cen[sub, axis], kind="mergesort")
        order[a:b] = sub[idx]
        mid = (a + b) // 2
        child[node] = n_nodes
        st_node[sp], st_a[sp], st_b[sp] = n_nodes, a, mid
        st_node[sp + 1], st_a[sp + 1], st_b[sp + 1] = n_nodes + 1, mid, b
        sp += 2
        n_nodes += 2
    return order, nlo[:n_nodes].copy(), nhi[:n_nodes].copy(), child[:n_nodes].copy(), \
        start[:n_nodes].copy(), count[:n_nodes].copy()


@nb.njit(cache=True)
def _box_d2(px, py, pz, lo, hi):
    dx = max(lo[0] - px, 0.0, px - hi[0])
    dy = max(lo[1] - py, 0.0, py - hi[1])
    dz = max(lo[2] - pz, 0.0, pz - hi[2])
    return dx * dx + dy * dy + dz * dz


@nb.njit(cache=True)
def _bvh_closest(qc, seed_d2, seed_f, seed_p, T, slack2, order, nlo, nhi, child, start,
                 count):
    """Closest face of each query, the lowest index among equally close, seeded with a
    face ``seed_f`` at ``seed_d2`` (and its point ``seed_p``): (m, 3) points, (m,) face,
    (m,) d².  A box whose distance² exceeds the best by more than rounding (a relative
    1e-12 and ``slack2``) is skipped — equally close faces are still compared by index —;
    the nearer child is searched first."""
    m = qc.shape[0]
    out_p = seed_p.copy()
    out_f = seed_f.copy()
    out_d = seed_d2.copy()
    stack = np.empty(256, np.int64)
    for i in range(m):
        px, py, pz = qc[i, 0], qc[i, 1], qc[i, 2]
        best, bf = out_d[i], out_f[i]
        bx, by, bz = out_p[i, 0], out_p[i, 1], out_p[i, 2]
        stack[0] = 0
        sp = 1
        while sp > 0:
            sp -= 1
            node = stack[sp]
            if _box_d2(px, py, pz, nlo[node], nhi[node]) > best * (1.0 + 1e-12) + slack2:
                continue
            if child[node] < 0:
                for j in range(start[node], start[node] + count[node]):
                    f = order[j]
                    x, y, z = _closest_on_triangle(px, py, pz, T[f])
                    d = (x - px) ** 2 + (y - py) ** 2 + (z - pz) ** 2
                    if d < best or (d == best and f < bf):
                        best, bf, bx, by, bz = d, f, x, y, z
                continue
            c0 = child[node]
            d0 = _box_d2(px, py, pz, nlo[c0], nhi[c0])
            d1 = _box_d2(px, py, pz, nlo[c0 + 1], nhi[c0 + 1])
            if d0 <= d1:   # push the farther first: the nearer is searched first
                stack[sp], stack[sp + 1] = c0 + 1, c0
            else:
                stack[sp], stack[sp + 1] = c0, c0 + 1
            sp += 2
        out_p[i, 0], out_p[i, 1], out_p[i, 2] = bx, by, bz
        out_f[i], out_d[i] = bf, best
    return out_p, out_f, out_d


@nb.njit(cache=True)
def _closest_on_triangle(px, py, pz, t):
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return ax, ay, az
    bpx, bpy, bpz = px - t[1, 0], py - t[1, 1], pz - t[1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return t[1, 0], t[1, 1], t[1, 2]
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        return ax + v * abx, ay + v * aby, az + v * abz
    cpx, cpy, cpz = px - t[2, 0], py - t[2, 1], pz - t[2, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return t[2, 0], t[2, 1], t[2, 2]
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        return ax + w * acx, ay + w * acy, az + w * acz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return (t[1, 0] + w * (t[2, 0] - t[1, 0]), t[1, 1] + w * (t[2, 1] - t[1, 1]),
                t[1, 2] + w * (t[2, 2] - t[1, 2]))
    den = 1.0 / (va + vb + vc)
    v = vb * den
    w = vc * den
    return (ax + abx * v + acx * w, ay + aby * v + acy * w, az + abz * v + acz * w)


def closest_point_on_triangles(p, a, b, c) -> np.ndarray:
    """Closest point of triangle (a, b, c) to p, row by row.

    Parameters
    ----------
    p, a, b, c : (K, 3) float64 — query points and triangle corners (non-degenerate).

    Returns
    -------
    (K, 3) float64.

    Notes
    -----
    Voronoi-region test of Ericson, *Real-Time Collision Detection* (2005), §5.1.5,
    vectorised: each row falls in exactly one region (vertex, edge or interior); the
    regions are written lowest priority first so Ericson's test order wins.
    """
    ab, ac = b - a, c - a
    ap, bp, cp = p - a, p - b, p - c
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = vb / denom
        w = vc / denom
        out = a + ab * v[:, None] + ac * w[:, None]  # interior
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        m = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        out[m] = (b + (c - b) * t_bc[:, None])[m]
        t_ac = d2 / (d2 - d6)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out[m] = (a + ac * t_ac[:, None])[m]
        m = (d6 >= 0) & (d5 <= d6)
        out[m] = c[m]
        t_ab = d1 / (d1 - d3)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out[m] = (a + ab * t_ab[:, None])[m]
        m = (d3 >= 0) & (d4 <= d3)
        out[m] = b[m]
        m = (d1 <= 0) & (d2 <= 0)
        out[m] = a[m]
    return out


def _areas(pos: np.ndarray, fcs: np.ndarray) -> np.ndarray:
    p = pos[fcs]
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def _size(pos: np.ndarray) -> float:
    ext = float(np.ptp(pos, axis=0).max()) if pos.shape[0] else 1.0
    return ext if ext > 0 else 1.0
