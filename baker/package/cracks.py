"""The crack graph of a bake on the output surface: the curves the writers draw (glTF
``LINES``, USD ``BasisCurves``) and what ``cracks.json`` records about every crack edge.
A tile's graph is periodic, in tile coordinates (:func:`tile_curves`), and drawn on its
material sample (:func:`tile_drawn`).
"""

from __future__ import annotations

import numpy as np

from baker.pipeline.bake import BakeResult
from baker.pipeline.tile_draw import tile_uv, wrap_offsets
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


def _boundary(res) -> np.ndarray:
    roots = np.unique(res.crack_roots) if res.crack_roots.size else np.zeros(0, np.int64)
    flags = np.zeros(roots.shape[0], np.uint8)
    if roots.size:  # a root is on a boundary if any of its copies is
        allf = np.zeros(int(res.vertex_root.max()) + 1, np.uint8)
        np.bitwise_or.at(allf, res.vertex_root, res.vertex_flags)
        flags = allf[roots]
    return np.where(flags & FIXED, "fixed", np.where(flags & FREE, "free", ""))


def tile_curves(result: BakeResult) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A tile's crack graph in tile coordinates: (P, 3) points (x, y in the tile, z the
    height), (P, 2) UVs in [0, 1), (E, 2) edges and (E, 2) wrap offsets (the tiles to add
    to an edge's second point to reach it from its first)."""
    res, period = result.sim, result.period
    if res.crack_roots.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 2), np.int64), \
            np.zeros((0, 2), np.int64)
    roots = np.unique(res.crack_roots)
    pts = res.positions[roots].astype(np.float64).copy()
    pts[:, :2] = np.mod(pts[:, :2], np.asarray(period))
    edges = np.searchsorted(roots, res.crack_roots).astype(np.int64)
    wrap = wrap_offsets(pts[edges[:, 0]], pts[edges[:, 1]], period)
    return pts, tile_uv(pts, period), edges, wrap


def tile_drawn(result: BakeResult, pts, edges, wrap):
    """The curves of a tile's graph on its material sample (:func:`baker.pipeline.tile.
    sample_plane`): one copy of the tile's graph on the sample's first tile, every edge
    that crosses the border drawn whole (shifted a tile on where its wrap is negative, so
    it stays on the sample)."""
    lx, ly = result.period
    L = np.asarray([lx, ly])
    shift = np.maximum(-wrap, 0)                           # (E, 2) tiles
    a = pts[edges[:, 0], :2] + shift * L
    b = pts[edges[:, 1], :2] + (wrap + shift) * L
    ha, hb = pts[edges[:, 0], 2], pts[edges[:, 1], 2]
    lo = result.L.positions[:, [0, 2]].min(axis=0)         # the sample's corner (uv 0, 0)

    def world(xy, height):
        return np.stack([xy[:, 0] + lo[0], height, xy[:, 1] + lo[1]], axis=1)

    p = np.stack([world(a, ha), world(b, hb)], axis=1).reshape(-1, 3)
    uv = np.stack([a / L, b / L], axis=1).reshape(-1, 2)
    return p, uv, np.arange(p.shape[0], dtype=np.int64).reshape(-1, 2)


def crack_graph(result: BakeResult) -> CrackGraph:
    """The :class:`~baker.package.asset.CrackGraph` of a bake.

    A point is on a boundary ("fixed" or "free", §4.1) if any copy of its root vertex is;
    birth times are normalised by the last crack's (Fig. 14); openings are the widened
    gaps (Eq. 15).
    """
    res = result.sim
    tile: dict = {}
    if result.period is None:
        pts, uv, edges = crack_curves(result)
    else:  # a tile: periodic, in tile coordinates, drawn on the material sample
        pts, uv, edges, wrap = tile_curves(result)
        tile = {"period": tuple(float(x) for x in result.period), "wrap": wrap,
                "drawn": tile_drawn(result, pts, edges, wrap)}
    boundary = _boundary(res)
    t_max = float(res.crack_time.max()) if res.crack_time.size else 0.0
    t_norm = res.crack_time / t_max if t_max > 0 else np.zeros_like(res.crack_time)
    return CrackGraph(pts, uv, edges, boundary, res.crack_event, t_norm, res.crack_pass,
                      np.asarray(result.openings), int(res.n_events), **tile)
