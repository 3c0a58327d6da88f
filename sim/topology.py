"""The topology of an input mesh for :class:`sim.mesh.CrackMesh`, built vectorised.

CrackMesh keeps its topology in Python (vertex → faces lists and an edge map keyed by
root pairs, :mod:`sim.mesh`); building it face by face cost ~5 s at 80,000 triangles on
a shared machine.  Here it is sorted out with numpy and turned into lists in a few
flat passes, with the cyclic garbage collector paused meanwhile (10⁵ fresh lists would
trigger repeated full rescans: 3× slower).  The result is identical, entry for entry
and in dict order, to the face-by-face scan (tested).
"""

from __future__ import annotations

import gc

import numpy as np


def initial_topology(fcs: np.ndarray, N: int):
    """(vf, edge_faces, once) of faces ``fcs`` (M, 3) int64 over N vertices; see
    :func:`_topology`.  Raises ValueError for a non-manifold or misoriented mesh."""
    was = gc.isenabled()
    gc.disable()
    try:
        return _topology(fcs, N)
    finally:
        if was:
            gc.enable()


def _topology(fcs: np.ndarray, N: int):
    """Vertex → faces lists, the edge map and the boundary edges of an input mesh.

    Vectorised equivalent of scanning faces f = 0, 1, … and corners k = 0, 1, 2: every
    ``vf[v]`` lists v's faces in increasing order, ``edge_faces`` is keyed by the sorted
    end points in order of first appearance, each list in scan order.  Raises ValueError
    for an edge with more than two faces or two faces traversing an edge the same way
    (the first such edge in the map's order).  Returns (vf, edge_faces, once) where
    ``once`` (B, 2) are the end points of the edges with one face.
    """
    flat = fcs.ravel()
    order = np.argsort(flat, kind="stable")  # (f, k) scan order within each vertex
    ptr = np.searchsorted(flat[order], np.arange(N + 1))
    fl = (order // 3).tolist()
    vf = [fl[ptr[i]:ptr[i + 1]] for i in range(N)]
    u, w = flat, np.roll(fcs, -1, axis=1).ravel()
    lo, hi = np.minimum(u, w), np.maximum(u, w)
    key = lo * N + hi
    by_key = np.argsort(key, kind="stable")
    sk = key[by_key]
    start = np.concatenate([[0], np.nonzero(sk[1:] != sk[:-1])[0] + 1])
    count = np.diff(np.concatenate([start, [sk.size]]))
    first = by_key[start]  # first appearance of every edge (scan index)
    group = np.argsort(first, kind="stable")  # edges in order of first appearance
    faces_of = (by_key // 3).tolist()
    st, ct = start.tolist(), count.tolist()
    lo_l, hi_l = lo[first].tolist(), hi[first].tolist()
    # manifold and oriented: ≤ 2 faces per edge, traversed in opposite directions; the
    # first offending edge in the map's order is reported
    rank = np.empty(group.size, np.int64)
    rank[group] = np.arange(group.size)
    two = np.nonzero(count == 2)[0]
    same = two[u[by_key[start[two]]] == u[by_key[start[two] + 1]]]  # same start: same way
    many = np.nonzero(count > 2)[0]
    if many.size or same.size:
        g_many = int(many[np.argmin(rank[many])]) if many.size else -1
        g_same = int(same[np.argmin(rank[same])]) if same.size else -1
        if g_same < 0 or (g_many >= 0 and rank[g_many] < rank[g_same]):
            g = g_many
            raise ValueError(f"faces: expected an edge-manifold mesh, edge {(lo_l[g], hi_l[g])} "
                             f"has {ct[g]} faces")
        g = g_same
        f0, f1 = faces_of[st[g]], faces_of[st[g] + 1]
        raise ValueError(f"faces: expected consistent orientation, faces {f0} and {f1} "
                         f"traverse edge {(lo_l[g], hi_l[g])} the same way")
    # the map itself (≤ 2 faces per edge now), built from flat lists: one pass in C-speed zips
    f0 = (by_key[start] // 3)[group].tolist()
    f1 = (by_key[np.minimum(start + 1, sk.size - 1)] // 3)[group].tolist()
    c = count[group].tolist()
    keys = zip(lo[first[group]].tolist(), hi[first[group]].tolist())
    edge_faces = dict(zip(keys, ([a, b] if n == 2 else [a] for a, b, n in zip(f0, f1, c))))
    once = np.column_stack([lo[first[count == 1]], hi[first[count == 1]]])
    return vf, edge_faces, once
