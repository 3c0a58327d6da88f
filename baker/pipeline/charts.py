"""UV charts of the output mesh L and the texels each one owns.

An atlas is a set of charts: pieces of L whose faces are joined edge to edge in UV as on
the surface.  xatlas packs its charts with padding between them, but an input's own UVs
(``keep_uvs``) may put two charts closer than a texel or let them touch.  A texel across
such a border used to average both charts' values — normals in two unrelated tangent
frames, a crack of one chart in the other's border — and edge padding could copy one
chart into the other's footprint.  Here every texel gets exactly one owner:

* :func:`uv_charts` — a chart id per L face: faces that share an edge of L whose two
  atlas corners coincide (the same L vertices at the same UVs) are one chart;
* :func:`chart_owners` — the owner of each texel by L's own triangles (the chart with
  most of the texel's samples; ties: the smaller id; −1 outside every chart), the
  ``prior`` that :func:`baker.pipeline.raster.rasterize` then holds the cracked surface
  to: a texel averages only its owner's samples (S drawn slightly past its chart, where
  widening slid a vertex across the border, cannot take another chart's texel), and
  :func:`baker.pipeline.pad.dilate_crack_free` fills a texel only from its own chart.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from . import raster


def uv_charts(atlas_faces: np.ndarray, uv: np.ndarray, vmapping: np.ndarray) -> np.ndarray:
    """(m,) int64 chart id per face, numbered 0… in order of each chart's first face.

    Parameters
    ----------
    atlas_faces : (m, 3) int atlas-vertex indices of L's faces.
    uv : (k, 2) float atlas UVs.
    vmapping : (k,) int the L vertex of each atlas vertex.

    Two faces are joined where they share an edge whose end points are the same L
    vertices with the same UVs (atlas vertices are first merged by (L vertex, u, v), so a
    file that repeats a vertex per face still gives whole charts); faces that meet only
    in 3-D (a seam) or only in UV (mirrored halves stacked on one another) stay apart.
    """
    atlas_faces = np.asarray(atlas_faces, np.int64)
    m = atlas_faces.shape[0]
    if m == 0:
        return np.zeros(0, np.int64)
    key = np.column_stack([np.asarray(vmapping, np.float64), np.asarray(uv, np.float64)])
    _, canon = np.unique(key, axis=0, return_inverse=True)
    cf = canon.reshape(-1)[atlas_faces]                       # (m, 3) merged atlas vertices
    a, b = cf, np.roll(cf, -1, axis=1)
    lo, hi = np.minimum(a, b).ravel(), np.maximum(a, b).ravel()
    face = np.repeat(np.arange(m), 3)
    order = np.lexsort((face, hi, lo))
    lo, hi, face = lo[order], hi[order], face[order]
    same = (lo[1:] == lo[:-1]) & (hi[1:] == hi[:-1])          # consecutive copies of an edge
    i, j = face[:-1][same], face[1:][same]
    graph = coo_matrix((np.ones(i.size), (i, j)), shape=(m, m))
    _, labels = connected_components(graph, directed=False)
    # renumber by first face, so the ids do not depend on scipy's traversal
    _, first = np.unique(labels, return_index=True)
    rank = np.empty(first.size, np.int64)
    rank[np.argsort(first)] = np.arange(first.size)
    return rank[labels]


def chart_owners(atlas_faces: np.ndarray, uv: np.ndarray, charts: np.ndarray, resolution,
                 supersample: int) -> np.ndarray:
    """(H, W) int64 the chart owning each texel by L's own triangles (−1: no chart).

    Rasterised as the maps are (``supersample`` samples per texel edge): a texel belongs
    to the chart with most of its samples, ties to the smaller id, so the owner map does
    not depend on the order of the faces.
    """
    atlas_faces = np.asarray(atlas_faces, np.int64)
    tri = np.asarray(uv, np.float64)[atlas_faces].reshape(-1, 2)
    faces = np.arange(tri.shape[0], dtype=np.int64).reshape(-1, 3)
    ras = raster.rasterize(tri, np.zeros((tri.shape[0], 1), np.float32), faces, resolution,
                           supersample=supersample, owner=np.asarray(charts, np.int64))
    return ras.owner
