"""The crack graph of a bake on the output surface: the curves the writers draw (glTF
``LINES``, USD ``BasisCurves``) and what ``cracks.json`` records about every crack edge.
"""

from __future__ import annotations

import numpy as np

from baker.pipeline.bake import BakeResult
from sim import FIXED, FREE

from .asset import CrackGraph


def crack_curves(result: BakeResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crack curves of a bake on the output surface: (P, 3) points, (P, 2) UVs, (E, 2)
    segments.  Each crack root vertex is placed on L through the barycentric coordinates
    of one of its corners (so the curves lie on the exported mesh, not on the lifted
    simulation mesh)."""
    res, L = result.sim, result.L
    if res.crack_roots.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 2), np.int64)
    roots = np.unique(res.crack_roots)
    corner_face = np.full(res.positions.shape[0], -1, np.int64)
    corner_k = np.zeros(res.positions.shape[0], np.int64)
    for k in (2, 1, 0):  # any corner of the root's vertices will do: take one per root
        corner_face[res.vertex_root[res.faces[:, k]]] = np.arange(res.faces.shape[0])
        corner_k[res.vertex_root[res.faces[:, k]]] = k
    f, k = corner_face[roots], corner_k[roots]
    b = res.corner_bary[f, k]  # (P, 3)
    lf = res.face_param[f]
    pts = np.einsum("pj,pjd->pd", b, L.positions[L.faces[lf]])
    uv = np.einsum("pj,pjd->pd", b, L.uv[L.atlas_faces[lf]])
    index = np.searchsorted(roots, res.crack_roots)
    return pts, uv, index.astype(np.int64)


def crack_graph(result: BakeResult) -> CrackGraph:
    """The :class:`~baker.package.asset.CrackGraph` of a bake.

    A point is on a boundary ("fixed" or "free", §4.1) if any copy of its root vertex is;
    birth times are normalised by the last crack's (Fig. 14); openings are the widened
    gaps (Eq. 15).
    """
    res = result.sim
    pts, uv, edges = crack_curves(result)
    roots = np.unique(res.crack_roots) if res.crack_roots.size else np.zeros(0, np.int64)
    flags = np.zeros(roots.shape[0], np.uint8)
    if roots.size:  # a root is on a boundary if any of its copies is
        allf = np.zeros(int(res.vertex_root.max()) + 1, np.uint8)
        np.bitwise_or.at(allf, res.vertex_root, res.vertex_flags)
        flags = allf[roots]
    boundary = np.where(flags & FIXED, "fixed", np.where(flags & FREE, "free", ""))
    t_max = float(res.crack_time.max()) if res.crack_time.size else 0.0
    t_norm = res.crack_time / t_max if t_max > 0 else np.zeros_like(res.crack_time)
    return CrackGraph(pts, uv, edges, boundary, res.crack_event, t_norm, res.crack_pass,
                      np.asarray(result.openings), int(res.n_events))
