"""Mesh repairs the loader applies to every input, each counted instead of printed.

In order (:func:`repair`):

1. **Weld** vertices closer than :data:`WELD_TOL` × the mesh's size (the largest extent
   of its bounding box), so the tolerance follows the mesh at any scale: STL files are
   triangle soups, CAD exporters write float32 corners that differ in the last bits.
   Vertices that share a position but not a texture coordinate stay apart (UV seams
   survive); they share one *surface vertex*.
2. Drop **degenerate** faces (a repeated welded vertex, or area ≤ :data:`AREA_TOL` ×
   size²) and **duplicate** faces (the same three welded vertices in either winding; the
   first is kept).
3. **Cut non-manifold edges**: an edge used by three or more faces joins none of them
   (each sheet keeps it as a free boundary edge), and a vertex where sheets meet only at
   that vertex is split into one per fan.  Open boundaries stay open.
4. **Orient** every sheet (faces connected across manifold edges) consistently: faces
   are flipped to agree with their neighbours (an edge of a non-orientable sheet, a
   Möbius strip, is cut instead), a closed sheet so that its volume is positive
   (outward; a sheet whose only boundary is cut non-manifold edges counts as closed),
   an open one so that most of its faces keep the file's winding.
5. Drop vertices no face uses.

Everything is vectorised (numpy, scipy.sparse.csgraph) so a million-triangle scan is
repaired in seconds; surviving faces keep their order, per-face data (materials) follow
them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components

WELD_TOL = 1e-7  #: weld distance × size: above float32 rounding (6e-8), far below features
UV_WELD_TOL = 1e-9  #: texture coordinates agree when within this (uv units)
AREA_TOL = 1e-12  #: zero-area faces: area ≤ this × size², the threshold CrackMesh rejects

#: Every key of :attr:`Repaired.repairs`, in report order.
REPAIR_KINDS = ("welded_vertices", "degenerate_faces", "duplicate_faces",
                "non_manifold_edges", "split_vertices", "flipped_faces", "unused_vertices")


@dataclass(frozen=True, eq=False)
class Repaired:
    """The repaired arrays.

    Attributes
    ----------
    positions : (N', 3) float64 — vertices (welded ones at the first occurrence's exact
        position; every vertex of one surface vertex has bit-identical coordinates).
    faces : (M', 3) int64 — surviving faces, in input order, reoriented where needed.
    uv : (N', 2) float64 or None — per vertex (NaN kept where the input had NaN).
    face_index : (M',) int64 — the input face of each surviving face.
    surface_vertex : (N',) int64 — the vertex of the welded, manifold surface each vertex
        belongs to (vertices split only by a UV seam share one).
    repairs : dict[str, int] — a count for every kind of :data:`REPAIR_KINDS`.
    """

    positions: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    face_index: np.ndarray
    surface_vertex: np.ndarray
    repairs: dict[str, int]


def repair(positions: np.ndarray, faces: np.ndarray, uv: np.ndarray | None = None
           ) -> Repaired:
    """Weld, drop bad faces, cut non-manifold edges, orient sheets (module docstring).

    Parameters
    ----------
    positions : (N, 3) float64 — finite positions.
    faces : (M, 3) int64 — triangles indexing ``positions``.
    uv : (N, 2) float64 or None — texture coordinates (NaN for vertices without); vertices
        are welded only where both the position and the uv agree.

    Returns
    -------
    :class:`Repaired` (zero faces when every face was degenerate).
    """
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    fcs = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    size = mesh_size(pos)
    pid = weld_positions(pos, WELD_TOL * size)             # (N,) welded position id
    npid = int(pid.max()) + 1 if pid.size else 0
    rep_pos = np.zeros((npid, 3))
    rep_pos[pid[::-1]] = pos[::-1]                          # first occurrence's position
    ukey = _uv_key(uv) if uv is not None else np.zeros(pos.shape[0], np.int64)
    vkey = pid * (int(ukey.max()) + 1) + ukey
    welded = pos.shape[0] - np.unique(vkey).size
    # -- degenerate and duplicate faces (in welded-position space)
    fp = pid[fcs]
    repeated = (fp[:, 0] == fp[:, 1]) | (fp[:, 1] == fp[:, 2]) | (fp[:, 0] == fp[:, 2])
    degen = repeated | (face_areas(rep_pos, fp) <= AREA_TOL * size * size)
    keep = np.nonzero(~degen)[0]
    dup = 0
    if keep.size:
        _, first = np.unique(np.sort(fp[keep], axis=1), axis=0, return_index=True)
        dup = keep.size - first.size
        keep = keep[np.sort(first)]
    fp, fv = fp[keep], fcs[keep]
    # -- sheets: cut non-manifold edges, orient, split fans
    flip, corner_group, cut = _sheets(rep_pos, fp)
    fv = np.where(flip[:, None], fv[:, [0, 2, 1]], fv)
    corner_group = np.where(flip[:, None], corner_group[:, [0, 2, 1]], corner_group)
    # a vertex = (surface vertex, uv); numbered in order of first use
    cu = ukey[fv].ravel()
    cg = corner_group.ravel()
    key = cg * (int(ukey.max()) + 1) + cu if cg.size else cg
    uniq, first_c, inv = np.unique(key, return_index=True, return_inverse=True)
    order = np.argsort(first_c, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    new_faces = rank[inv.ravel()].reshape(-1, 3).astype(np.int64)
    src_corner = first_c[order]                             # a corner of each new vertex
    src_vertex = fv.ravel()[src_corner]
    _, surf = np.unique(cg[src_corner], return_inverse=True)
    used_pids = np.unique(fp).size if fp.size else 0
    n_groups = np.unique(cg).size if cg.size else 0
    used_v = np.unique(vkey[fv.ravel()]).size if fv.size else 0
    repairs = {"welded_vertices": int(welded), "degenerate_faces": int(degen.sum()),
               "duplicate_faces": int(dup), "non_manifold_edges": int(cut),
               "split_vertices": int(n_groups - used_pids), "flipped_faces": int(flip.sum()),
               "unused_vertices": int(np.unique(vkey).size - used_v)}
    out_uv = None if uv is None else np.ascontiguousarray(uv[src_vertex], dtype=np.float64)
    return Repaired(np.ascontiguousarray(rep_pos[pid[src_vertex]]), new_faces, out_uv,
                    keep.astype(np.int64), surf.reshape(-1).astype(np.int64), repairs)


def _sheets(pos: np.ndarray, fp: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Orientation and fan split of faces ``fp`` (M, 3) over welded vertices.

    Returns (flip (M,) bool — reverse this face; corner_group (M, 3) int64 — the split
    surface vertex of each corner, in the face's *original* corner order; the number of
    edges cut: non-manifold ones and those that make a sheet non-orientable).
    """
    M = fp.shape[0]
    if M == 0:
        return np.zeros(0, bool), np.zeros((0, 3), np.int64), 0
    a = fp.ravel()                                          # half-edge k of face f: corner
    b = fp[:, [1, 2, 0]].ravel()                            # k → k+1
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    n = int(fp.max()) + 1
    ekey = lo * n + hi
    _, eid, count = np.unique(ekey, return_inverse=True, return_counts=True)
    eid = eid.ravel()
    # the two half-edges of every edge used by exactly two faces
    he = np.nonzero(count[eid] == 2)[0]
    he = he[np.argsort(eid[he], kind="stable")]
    h0, h1 = he[0::2], he[1::2]
    f0, f1 = h0 // 3, h1 // 3
    same_dir = a[h0] == a[h1]                               # inconsistent winding
    cut = int((count > 2).sum())
    # orientation: faces f+ (0..M-1) and f- (M..2M-1); consistent neighbours join f+–g+
    # and f-–g-, inconsistent ones f+–g- and f-–g+
    g0 = np.where(same_dir, f1 + M, f1)
    g1 = np.where(same_dir, f1, f1 + M)
    rows = np.concatenate([f0, f0 + M])
    cols = np.concatenate([g0, g1])
    _, lab = connected_components(_graph(rows, cols, 2 * M), directed=False)
    bad = lab[:M] == lab[M:]
    keep_pair = np.ones(f0.size, bool)
    if bad.any():  # non-orientable sheets: cut the edges that disagree with a BFS tree
        keep_pair, extra = _cut_non_orientable(M, f0, f1, same_dir, bad)
        cut += extra
        rows = np.concatenate([f0[keep_pair], f0[keep_pair] + M])
        cols = np.concatenate([g0[keep_pair], g1[keep_pair]])
        _, lab = connected_components(_graph(rows, cols, 2 * M), directed=False)
    flip = lab[:M] > lab[M:]                                # one of the two copies, canonical
    # sheets: faces connected across kept manifold edges
    nsheet, sheet = connected_components(_graph(f0[keep_pair], f1[keep_pair], M),
                                         directed=False)
    closed = np.ones(nsheet, bool)
    # closed: no free boundary edge (an edge of one face); a slit where a non-manifold
    # edge was cut still encloses a volume (two CAD bodies touching along an edge)
    free_he = count[eid] == 1
    closed[np.unique(sheet[np.nonzero(free_he)[0] // 3])] = False
    p = pos[fp]
    vol = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2]))
    svol = np.bincount(sheet, np.where(flip, -vol, vol), nsheet)
    sflip = np.bincount(sheet, flip.astype(float), nsheet)
    ssize = np.bincount(sheet, minlength=nsheet)
    invert = np.where(closed, svol < 0, sflip > ssize / 2.0)
    flip ^= invert[sheet]
    # fan split: corners at one welded vertex join across every kept manifold edge
    k0, k1 = h0 % 3, h1 % 3
    c_a0, c_b0 = 3 * f0 + k0, 3 * f0 + (k0 + 1) % 3         # corners of half-edge h0
    c_a1, c_b1 = 3 * f1 + k1, 3 * f1 + (k1 + 1) % 3
    # h0 goes a→b; h1 goes b→a (consistent) or a→b (same direction)
    j_a = np.where(same_dir, c_a1, c_b1)
    j_b = np.where(same_dir, c_b1, c_a1)
    kp = keep_pair
    rows = np.concatenate([c_a0[kp], c_b0[kp]])
    cols = np.concatenate([j_a[kp], j_b[kp]])
    _, group = connected_components(_graph(rows, cols, 3 * M), directed=False)
    return flip, group.reshape(M, 3).astype(np.int64), cut


def _cut_non_orientable(M, f0, f1, same_dir, bad) -> tuple[np.ndarray, int]:
    """Keep the face pairs of a BFS spanning forest of each non-orientable sheet and the
    pairs that agree with its parity; returns (keep (P,) bool, number cut)."""
    g = _graph(f0, f1, M)
    rel = {}
    sel = bad[f0]
    for x, y, s in zip(f0[sel].tolist(), f1[sel].tolist(), same_dir[sel].tolist()):
        rel[(x, y)] = rel[(y, x)] = s
    parity = np.zeros(M, bool)
    seen = np.zeros(M, bool)
    for root in np.nonzero(bad)[0]:
        if seen[root]:
            continue
        order, pred = breadth_first_order(g, int(root), directed=False)
        seen[order] = True
        for f in order[1:]:
            parity[f] = parity[pred[f]] ^ rel[(int(f), int(pred[f]))]
    keep = ~bad[f0] | ((parity[f0] ^ parity[f1]) == same_dir)
    return keep, int((~keep).sum())


def _graph(rows: np.ndarray, cols: np.ndarray, n: int):
    return coo_matrix((np.ones(rows.size, np.int8), (rows, cols)), shape=(n, n)).tocsr()


def weld_positions(pos: np.ndarray, tol: float) -> np.ndarray:
    """(N,) id of each point after merging points closer than ``tol`` (chains merge
    too), numbered in order of first occurrence."""
    from scipy.spatial import cKDTree

    if pos.shape[0] == 0:
        return np.zeros(0, np.int64)
    uniq, first, inv = np.unique(pos, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    pairs = cKDTree(uniq).query_pairs(tol, output_type="ndarray") if tol > 0 else \
        np.zeros((0, 2), np.int64)
    if pairs.shape[0]:
        _, lab = connected_components(_graph(pairs[:, 0], pairs[:, 1], uniq.shape[0]),
                                      directed=False)
    else:
        lab = np.arange(uniq.shape[0])
    pid = lab[inv]
    # renumber in order of first occurrence
    _, firstp, invp = np.unique(pid, return_index=True, return_inverse=True)
    order = np.argsort(firstp, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return rank[invp.reshape(-1)].astype(np.int64)


def _uv_key(uv: np.ndarray) -> np.ndarray:
    """(N,) int64 id of each texture coordinate on a UV_WELD_TOL grid (NaN: its own id)."""
    u = np.asarray(uv, np.float64)
    nan = ~np.isfinite(u).all(axis=1)
    q = np.round(np.where(nan[:, None], 0.0, u) / UV_WELD_TOL).astype(np.int64)
    q = np.column_stack([q, nan])
    _, inv = np.unique(q, axis=0, return_inverse=True)
    return inv.reshape(-1).astype(np.int64)


def face_areas(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(M,) triangle areas."""
    p = pos[faces]
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def mesh_size(pos: np.ndarray) -> float:
    """Largest bounding-box extent (1 for a point-sized mesh): every tolerance is
    relative to it."""
    if pos.shape[0] == 0:
        return 1.0
    ext = float(np.ptp(pos, axis=0).max())
    return ext if ext > 0 else 1.0
