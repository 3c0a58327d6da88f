"""The simulation mesh S as a conforming refinement of the output mesh L.

The baker simulates on a fine mesh S and bakes onto a coarse output mesh L; S lies in
L's parameterisation: every S face sits inside one L face (``face_param``) and every S
corner carries barycentric coordinates in that L face (``corner_bary``) — the
parameter mesh of :class:`sim.mesh.CrackMesh` (Iben & O'Brien 2009, §4.3).

Refinement is longest-edge bisection (Rivara 1984) driven by terminal edges: an edge
that is the longest edge of every face on it is split at its midpoint together with
all those faces, each by its own longest edge; passes repeat until every edge is at
most ``target_edge``.  Properties, by construction:

* conforming: a split edge is split in every face that has it, so S is a proper mesh
  (shared vertices are single vertices, S is watertight where L is) with L's
  orientation;
* quality: every face is only ever bisected through its longest edge, so the smallest
  angle of S is at least half the smallest angle of L (Rosenberg & Stenger 1975);
* exact parameterisation: a new vertex is the midpoint of an edge, in 3-D and in each
  incident face's own barycentric coordinates (dyadic, so exact in floating point).

:func:`lift` then moves S onto the dense input surface when L was simplified from it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .meshcheck import checked_mesh

MAX_FACES = 5_000_000  #: refuse refinements larger than this (target_edge too small?)
AREA_TOL = 1e-12  #: faces with area ≤ this × size² are degenerate: refused (lift: skipped)
LIFT_CHUNK = 16384  #: lift: query points per batch (bounds the candidate-pair memory)


@dataclass(frozen=True, eq=False)
class Refined:
    """A refinement S of an output mesh L.

    Attributes
    ----------
    positions : (n, 3) float64 — S vertex positions (on L).
    faces : (m, 3) int64 — S triangles, counter-clockwise like their L face.
    face_param : (m,) int64 — the L face containing each S face.
    corner_bary : (m, 3, 3) float64 — barycentric coordinates of each S corner in its
        own L face: ``positions[faces[i, k]] = corner_bary[i, k] @ Lp[Lf[face_param[i]]]``
        (Lp, Lf: the L positions and faces).
    vertex_l : (n,) int64 — the L vertex each S vertex coincides with, −1 for new ones.
    target_edge : float — the requested maximum edge length (mesh units).
    passes : int — bisection passes made.
    """

    positions: np.ndarray
    faces: np.ndarray
    face_param: np.ndarray
    corner_bary: np.ndarray
    vertex_l: np.ndarray
    target_edge: float
    passes: int


def refine(L_positions, L_faces, target_edge: float, *, max_faces: int = MAX_FACES) -> Refined:
    """Refine L by longest-edge bisection until every edge is ≤ ``target_edge``.

    Parameters
    ----------
    L_positions : (N, 3) array_like of float — output-mesh positions (mesh units).
    L_faces : (M, 3) array_like of int — output-mesh triangles (non-degenerate).
    target_edge : float — maximum edge length of S, mesh units (> 0).
    max_faces : int — raise instead of making more faces than this.

    Returns
    -------
    Refined — S with ``face_param``/``corner_bary`` into L.  L vertices not used by any
    face are not carried over (see ``vertex_l``).

    Raises
    ------
    ValueError
        Bad shapes or values, degenerate L faces, or more than ``max_faces`` faces.

    Notes
    -----
    Each pass is vectorised over all faces: unique edges, a total order on edges
    (squared length, ties by vertex ids) so that every face has exactly one longest
    edge, the terminal edges longer than ``target_edge`` (every longest-edge
    propagation path from a too-long face ends at such an edge, so each pass splits at
    least one), and the two-way split of every face on them.  About 2–3 passes per
    halving of the edge length.
    """
    pos, fcs = checked_mesh(L_positions, L_faces, "L_positions", "L_faces")
    h = float(target_edge)
    if not (h > 0 and np.isfinite(h)):
        raise ValueError(f"target_edge: expected a positive length, got {target_edge!r}")
    size = _size(pos)
    area = _areas(pos, fcs)
    bad = np.nonzero(area <= AREA_TOL * size * size)[0]
    if bad.size:
        raise ValueError(f"L_faces: expected non-degenerate triangles, {bad.size} have zero "
                         f"area (first: face {bad[0]})")
    estimate = int(np.ceil((area / (0.25 * np.sqrt(3.0) * h * h)).sum()))  # equilateral S
    if estimate > max_faces:
        raise ValueError(f"target_edge: {h:g} would make about {estimate} faces, more than "
                         f"max_faces={max_faces}; expected a larger target_edge")

    # carry over only the used L vertices
    used = np.zeros(pos.shape[0], bool)
    used[fcs.ravel()] = True
    vertex_l = np.nonzero(used)[0].astype(np.int64)
    remap = np.cumsum(used) - 1
    P = pos[used]
    F = remap[fcs].astype(np.int64)
    M = F.shape[0]
    fp = np.arange(M, dtype=np.int64)
    B = np.broadcast_to(np.eye(3), (M, 3, 3)).copy()
    h2 = h * h
    passes = 0
    while True:
        n, m = P.shape[0], F.shape[0]
        a, b = F, F[:, [1, 2, 0]]
        key = np.minimum(a, b) * n + np.maximum(a, b)  # (m, 3) undirected edge keys
        uniq, inv = np.unique(key.ravel(), return_inverse=True)
        inv = inv.reshape(m, 3)
        ea, eb = uniq // n, uniq % n
        d = P[ea] - P[eb]
        len2 = np.einsum("ij,ij->i", d, d)
        rank = np.empty(uniq.size, np.int64)  # total order: length, then key
        rank[np.lexsort((uniq, len2))] = np.arange(uniq.size)
        le = np.argmax(rank[inv], axis=1)  # local index of each face's longest edge
        fe = inv[np.arange(m), le]
        if not np.any(len2[fe] > h2):
            break
        n_faces_on = np.bincount(inv.ravel(), minlength=uniq.size)
        n_longest = np.bincount(fe, minlength=uniq.size)
        split = (n_faces_on == n_longest) & (len2 > h2)  # terminal and too long
        se = np.nonzero(split)[0]
        sf = np.nonzero(split[fe])[0]
        if m + sf.size > max_faces:
            raise ValueError(f"target_edge: {h:g} makes more than max_faces={max_faces} "
                             "faces; expected a larger target_edge")
        new_id = np.full(uniq.size, -1, np.int64)
        new_id[se] = n + np.arange(se.size)
        P = np.concatenate([P, 0.5 * (P[ea[se]] + P[eb[se]])])
        k = le[sf]
        k1, k2 = (k + 1) % 3, (k + 2) % 3
        c0, c1, c2 = F[sf, k], F[sf, k1], F[sf, k2]
        mid = new_id[fe[sf]]
        B0, B1, B2 = B[sf, k], B[sf, k1], B[sf, k2]
        Bm = 0.5 * (B0 + B1)
        # (c0, c1, c2) → (c0, mid, c2) in place and (mid, c1, c2) appended: orientation kept
        F[sf] = np.column_stack([c0, mid, c2])
        B[sf] = np.stack([B0, Bm, B2], axis=1)
        F = np.concatenate([F, np.column_stack([mid, c1, c2])])
        B = np.concatenate([B, np.stack([Bm, B1, B2], axis=1)])
        fp = np.concatenate([fp, fp[sf]])
        passes += 1
    vl = np.full(P.shape[0], -1, np.int64)
    vl[:vertex_l.size] = vertex_l
    return Refined(positions=P, faces=F, face_param=fp, corner_bary=B, vertex_l=vl,
                   target_edge=h, passes=passes)


def lift(refined: Refined, input_positions, input_faces) -> np.ndarray:
    """Move every S vertex to the closest point of the original (dense) input surface.

    Used when L was simplified from the input: S then follows the input's detail while
    keeping its topology and its parameterisation in L (``refined.corner_bary`` and
    ``face_param`` are not touched; build the CrackMesh without ``param_positions``).

    Parameters
    ----------
    refined : Refined — from :func:`refine`.
    input_positions : (P, 3) array_like of float — the dense input's vertices.
    input_faces : (Q, 3) array_like of int — its triangles.

    Returns
    -------
    (n, 3) float64 — the lifted S positions.
    """
    closest, _, _ = closest_points(refined.positions, input_positions, input_faces)
    return closest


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
    The nearest mesh vertex (k-d tree) bounds the distance ``d``; a face can be closer
    only if its centroid lies within ``d + r`` of the query, ``r`` being the face's
    largest centroid–corner distance.  Faces are grouped by ``r`` (powers of two), each
    group searched with its own k-d tree of centroids, and every candidate face is
    tested exactly with :func:`closest_point_on_triangles`.  Zero-area faces are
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
    vert_tree = cKDTree(V[np.unique(Fc[keep])])
    level = np.floor(np.log2(np.maximum(rad, 1e-300) / rad.max())).astype(np.int64)
    level = np.maximum(level, -30)  # ≤ 31 groups; the smallest holds all tinier faces
    groups = []
    for lv in np.unique(level):
        members = np.nonzero(level == lv)[0]
        groups.append((members, cKDTree(cen[members]), float(rad[members].max())))
    slack = 1e-9 * size  # the bound is exact; this covers rounding only

    n = q.shape[0]
    out_p = np.empty((n, 3))
    out_f = np.empty(n, np.int64)
    out_d = np.empty(n)
    for s in range(0, n, LIFT_CHUNK):
        qc = q[s:s + LIFT_CHUNK]
        dv, _ = vert_tree.query(qc)
        qi_parts, ti_parts = [], []
        for members, tree, r in groups:
            hits = tree.query_ball_point(qc, dv + r + slack)
            lens = np.fromiter((len(x) for x in hits), np.int64, count=len(hits))
            if lens.sum() == 0:
                continue
            qi_parts.append(np.repeat(np.arange(qc.shape[0]), lens))
            ti_parts.append(members[np.concatenate([np.asarray(x, np.int64) for x in hits])])
        qi = np.concatenate(qi_parts)
        ti = np.concatenate(ti_parts)
        cp = closest_point_on_triangles(qc[qi], T[ti, 0], T[ti, 1], T[ti, 2])
        d2 = ((cp - qc[qi]) ** 2).sum(axis=1)
        order = np.lexsort((ti, d2, qi))
        qs = qi[order]
        first = order[np.concatenate([[True], qs[1:] != qs[:-1]])]
        # every query has a candidate: the faces around its nearest vertex
        out_p[s:s + qc.shape[0]] = cp[first]
        out_f[s:s + qc.shape[0]] = keep[ti[first]]
        out_d[s:s + qc.shape[0]] = np.sqrt(d2[first])
    return out_p, out_f, out_d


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
