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
  :func:`baker.pipeline.pad.dilate_crack_free` fills a texel only from its own chart;
* :func:`fill_faces_without_texels` — every L face gets a texel: a face of a texel or two
  whose simulation faces hit no raster sample (slivers, tiny charts) is drawn
  conservatively into the empty texel nearest its UV centroid.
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


def padded_charts(owner: np.ndarray, coverage: np.ndarray, padding: float) -> np.ndarray:
    """(H, W) int64 the chart of every texel the padded maps hold a chart's values in:
    the owner of a covered texel; in the padding its owner, else the chart of its nearest
    covered texel (the chart :func:`baker.pipeline.pad.dilate_crack_free` fills it from);
    −1 beyond ``padding`` texels."""
    from scipy import ndimage

    empty = coverage <= 0
    if not (~empty).any():
        return np.full(owner.shape, -1, np.int64)
    d, (iy, ix) = ndimage.distance_transform_edt(empty, return_indices=True)
    out = np.where(owner >= 0, owner, owner[iy, ix])
    out[~empty] = owner[~empty]
    out[empty & (d > padding)] = -1
    return out


def fill_faces_without_texels(values: np.ndarray, coverage: np.ndarray, owner: np.ndarray,
                              atlas_faces: np.ndarray, uv: np.ndarray, charts: np.ndarray,
                              draw_uv: np.ndarray, draw_attributes: np.ndarray,
                              draw_l_face: np.ndarray, supersample: int,
                              neutral: np.ndarray) -> np.ndarray:
    """Give every L face a texel of its own chart; returns the faces that still have none.

    A face *has a texel* when a texel covered by its chart (``coverage`` > 0 and
    ``owner`` = its chart) is in the bilinear footprint of its UV centroid or touched by
    its UV triangle (conservatively: the texel's square meets the triangle).  For a face
    without one, the touched texels that nothing covers are candidates; the one nearest
    the centroid (ties: row-major first) gets the face's drawn triangles (``draw_*`` with
    ``draw_l_face`` = the face) drawn conservatively — their values at the nearest point
    of the triangles; ``neutral`` (C,) where the face holds no drawn triangle —,
    coverage 1 / ``supersample``² (one sample's worth) and the face's chart as owner.  A
    texel another face covers is never taken.  ``values`` (H, W, C), ``coverage`` and
    ``owner`` (H, W) are updated in place.

    Returns
    -------
    (k,) int64 the faces left without a texel (every texel they touch is another
    chart's).
    """
    H, W = coverage.shape
    atlas_faces = np.asarray(atlas_faces, np.int64)
    tri = np.asarray(uv, np.float64)[atlas_faces]                       # (m, 3, 2)
    c = tri.mean(axis=1) * (W, H)
    cx = np.clip(np.floor(c[:, 0]).astype(np.int64), 0, W - 1)
    cy = np.clip(np.floor(c[:, 1]).astype(np.int64), 0, H - 1)
    has = (coverage[cy, cx] > 0) & (owner[cy, cx] == charts)
    # or a texel of its chart in the bilinear footprint of its centroid (no GL needed)
    x0 = np.floor(c[:, 0] - 0.5).astype(np.int64)
    y0 = np.floor(c[:, 1] - 0.5).astype(np.int64)
    for dy in (0, 1):
        for dx in (0, 1):
            x, y = np.clip(x0 + dx, 0, W - 1), np.clip(y0 + dy, 0, H - 1)
            has |= (coverage[y, x] > 0) & (owner[y, x] == charts)
    missing = np.flatnonzero(~has)
    if missing.size == 0:
        return missing
    left = []
    draw_tri = np.asarray(draw_uv, np.float64).reshape(-1, 3, 2) * (W, H)   # in texels
    attrs = np.asarray(draw_attributes, np.float32).reshape(-1, 3, draw_attributes.shape[-1])
    order = np.argsort(draw_l_face, kind="stable")
    starts = np.searchsorted(draw_l_face[order], missing)
    ends = np.searchsorted(draw_l_face[order], missing, side="right")
    tex = tri * (W, H)
    for f, s0, s1 in zip(missing, starts, ends):   # a few faces per bake, each in a window
        sel = order[s0:s1]
        pts = tex[f] if sel.size == 0 else np.concatenate([tex[f], draw_tri[sel].reshape(-1, 2)])
        x0 = int(np.clip(np.floor(pts[:, 0].min()) - 1, 0, W - 1))
        y0 = int(np.clip(np.floor(pts[:, 1].min()) - 1, 0, H - 1))
        x1 = int(np.clip(np.floor(pts[:, 0].max()) + 2, x0 + 1, W))
        y1 = int(np.clip(np.floor(pts[:, 1].max()) + 2, y0 + 1, H))
        size = np.array([x1 - x0, y1 - y0], np.float64)
        # the window's texels are the map's texels (whole-texel offset): same sampling
        touched = raster.rasterize((tex[f] - (x0, y0)) / size, np.zeros((3, 1), np.float32),
                                   [[0, 1, 2]], (y1 - y0, x1 - x0),
                                   conservative=True).coverage > 0
        win_cov, win_own = coverage[y0:y1, x0:x1], owner[y0:y1, x0:x1]
        if (touched & (win_cov > 0) & (win_own == charts[f])).any():
            continue                      # a texel of its chart beside the centroid's
        ys, xs = np.nonzero(touched & (win_cov <= 0))
        if ys.size == 0:
            left.append(f)
            continue
        d = (x0 + xs + 0.5 - c[f, 0]) ** 2 + (y0 + ys + 0.5 - c[f, 1]) ** 2
        k = np.lexsort((xs, ys, d))[0]
        y, x = ys[k], xs[k]
        coverage[y0 + y, x0 + x] = 1.0 / supersample ** 2
        owner[y0 + y, x0 + x] = charts[f]
        if sel.size == 0:                 # no simulation face inside (collapsed in 3-D)
            values[y0 + y, x0 + x] = neutral
            continue
        ras = raster.rasterize((draw_tri[sel].reshape(-1, 2) - (x0, y0)) / size,
                               attrs[sel].reshape(-1, attrs.shape[-1]),
                               np.arange(3 * sel.size).reshape(-1, 3), (y1 - y0, x1 - x0),
                               conservative=True)
        values[y0 + y, x0 + x] = neutral if not (ras.coverage > 0).any() else \
            ras.values[y, x] if ras.coverage[y, x] > 0 else _nearest_value(ras, y, x)
    return np.asarray(left, np.int64)


def _nearest_value(ras, y: int, x: int) -> np.ndarray:
    """The value of the covered texel of ``ras`` nearest (y, x)."""
    ys, xs = np.nonzero(ras.coverage > 0)
    k = np.argmin((ys - y) ** 2 + (xs - x) ** 2)
    return ras.values[ys[k], xs[k]]
