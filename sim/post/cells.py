"""Crack-bounded cells: connected regions of faces (Iben & O'Brien 2009, §5, Figs. 11–13).

Two faces are in the same cell when they share an edge that is not a crack edge, i.e.
the same actual vertex pair (crack sides are distinct vertices) whose roots are not a
crack edge.  Cells are what curling lifts and what a renderer may colour apart; cracks
that end inside a region (dangling tips) do not split it.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..mesh import SimResult
from .gaps import require_result
from .thin import face_crack_edges


@nb.njit(cache=True)
def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    """Union-find over ``n`` items joined by ``pairs`` (P, 2); returns each item's root,
    the smallest item of its component."""
    parent = np.arange(n)
    for i in range(pairs.shape[0]):
        a = pairs[i, 0]
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        b = pairs[i, 1]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a < b:
            parent[b] = a
        elif b < a:
            parent[a] = b
    for i in range(n):
        r = i
        while parent[r] != r:
            r = parent[r]
        parent[i] = r
    return parent


def cells(result: SimResult, *, return_count: bool = False):
    """Cell id of every face.

    Parameters
    ----------
    result : :class:`~sim.mesh.SimResult`.
    return_count : bool — also return the number of cells.

    Returns
    -------
    ids : (M,) int64 — cell of each face, numbered 0 … n − 1 in order of each cell's
        lowest face index (deterministic).
    n : int — number of cells (only with ``return_count``).
    """
    require_result(result)
    F = result.faces
    M, N = F.shape[0], result.positions.shape[0]
    u = F.ravel()
    w = np.roll(F, -1, axis=1).ravel()
    key = np.minimum(u, w) * N + np.maximum(u, w)
    open_edge = (face_crack_edges(result) < 0).ravel()
    face = np.repeat(np.arange(M, dtype=np.int64), 3)
    key, face = key[open_edge], face[open_edge]
    order = np.argsort(key, kind="stable")
    key, face = key[order], face[order]
    same = key[1:] == key[:-1]
    pairs = np.column_stack([face[:-1][same], face[1:][same]])
    root = _components(M, np.ascontiguousarray(pairs))
    _, ids = np.unique(root, return_inverse=True)
    ids = ids.astype(np.int64)
    if return_count:
        return ids, int(ids.max()) + 1 if M else 0
    return ids
