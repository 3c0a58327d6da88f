"""Edge padding of baked maps.

A baked map holds meaningful values only inside its UV islands; the GPU's mip chain
averages texels across island borders, so every empty texel near an island must carry the
island's value or lower mip levels bleed background into it.  :func:`dilate` copies into
each empty texel the value of its nearest covered texel (exact Euclidean distance
transform, ``scipy.ndimage.distance_transform_edt``).  :func:`padding_for` gives the padding
we ship: 16 px at 2048², scaled with the size (docs/conventions.md, "padding").
"""

from __future__ import annotations

import math

import numpy as np

#: Padding at the reference size: 16 texels at 2048² (docs/conventions.md, "padding").
PADDING_AT_2048 = 16
#: Smallest padding for tiny maps: a bilinear sample at an island's border reads 1.5
#: texels out, and the cracked surface's coverage can stop a texel short of L's border
#: (where a crack meets it), so three texels keep it off the background.
MIN_PADDING = 3


def padding_for(resolution) -> int:
    """Edge padding in texels for a map of ``resolution``: ⌈max(16 · R / 2048, 3)⌉.

    Parameters
    ----------
    resolution : int or (int, int)
        Map size; for ``(H, W)`` the larger side counts.

    Returns
    -------
    int
        16 at 2048, 32 at 4096, 8 at 1024, never less than 3.
    """
    r = resolution if isinstance(resolution, (int, np.integer)) else max(resolution)
    if r < 1:
        raise ValueError(f"resolution: expected a positive size, got {resolution!r}")
    return math.ceil(max(PADDING_AT_2048 * r / 2048.0, MIN_PADDING))


def dilate(values, coverage, padding_px: float, *, fill_all: bool = False,
           background=None) -> np.ndarray:
    """Edge padding: give empty texels near islands the value of their nearest covered texel.

    Parameters
    ----------
    values : array_like
        (H, W) or (H, W, C) map, e.g. :attr:`baker.pipeline.raster.Raster.values` (already
        coverage-normalised, so partially covered texels are final).
    coverage : array_like
        (H, W) coverage in [0, 1]; texels with ``coverage == 0`` are empty.
    padding_px : float
        Fill empty texels whose Euclidean distance (in texels, centre to centre) to the
        nearest covered texel is ≤ ``padding_px`` (see :func:`padding_for`).
    fill_all : bool, optional
        Fill every empty texel, however far (a whole-image Voronoi fill).
    background : scalar or (C,) array_like, optional
        Value for the empty texels beyond the padding (default: left as they are).

    Returns
    -------
    numpy.ndarray
        A new array shaped and typed like ``values``; covered texels (partial ones included)
        are unchanged, filled texels hold exact copies of their nearest covered texel (ties
        broken deterministically by scipy), texels beyond the padding keep their value.
        Without any covered texel the input is returned as a copy.
    """
    from scipy import ndimage

    values = np.asarray(values)
    coverage = np.asarray(coverage)
    if values.ndim not in (2, 3):
        raise ValueError(f"values: expected an (H, W) or (H, W, C) array, got {values.shape}")
    if coverage.shape != values.shape[:2]:
        raise ValueError(f"coverage: expected shape {values.shape[:2]} to match values, "
                         f"got {coverage.shape}")
    if not (fill_all or (np.isfinite(padding_px) and padding_px >= 0)):
        raise ValueError(f"padding_px: expected a distance ≥ 0 in texels, got {padding_px!r}")
    out = values.copy()
    empty = coverage <= 0
    if not empty.any() or empty.all():
        return out
    dist, (iy, ix) = ndimage.distance_transform_edt(empty, return_indices=True)
    fill = empty if fill_all else empty & (dist <= padding_px)
    out[fill] = values[iy[fill], ix[fill]]
    if background is not None and not fill_all:
        out[empty & ~fill] = background
    return out


#: Texels beyond an island that a bilinear sample at the island's border reads: the 2 × 2
#: footprint of a sample on the border reaches at most 1.5 texels out (diagonally).
FOOTPRINT_PX = 2.0


def dilate_crack_free(values, coverage, padding_px: float, crack, *, background=None,
                      footprint_px: float = FOOTPRINT_PX, owner=None) -> np.ndarray:
    """Edge padding that does not smear cracks into the padding.

    Empty texels within ``footprint_px`` of an island (what bilinear sampling at its
    border reads) take their nearest covered texel, cracks included, as :func:`dilate`;
    farther, up to ``padding_px`` (what the coarser mip levels read), the nearest covered
    texel *without* a crack (``crack`` ≤ 0).  A crack that runs along a chart border used
    to be copied across the whole padding, solid blocks a padding wide in the crack mask
    and the normal map; now it reaches two texels out, and the mip levels see the surface
    beside it.

    Parameters
    ----------
    values, coverage, padding_px, background : as for :func:`dilate`.
    crack : (H, W) crack coverage of the covered texels (the crack mask).
    footprint_px : padding copied as is (default :data:`FOOTPRINT_PX`).
    owner : (H, W) int, optional
        The chart owning each texel (−1: none; :attr:`baker.pipeline.raster.Raster.owner`).
        An empty texel then belongs to its owner, or where it has none to the chart of
        its nearest covered texel, and is filled only from that chart's texels (the
        nearest of them, or the nearest crack-free one beyond the footprint): padding
        never copies one chart into another's texels, however close the charts lie.

    Returns
    -------
    numpy.ndarray like ``values``; covered texels unchanged.
    """
    from scipy import ndimage

    values = np.asarray(values)
    coverage = np.asarray(coverage)
    if owner is not None:
        return _dilate_owned(values, coverage, padding_px, np.asarray(crack),
                             np.asarray(owner, np.int64), background, footprint_px)
    near = dilate(values, coverage, min(footprint_px, padding_px), background=None)
    empty = coverage <= 0
    clean = ~empty & (np.asarray(crack) <= 0)
    if not empty.any() or not clean.any():
        return dilate(values, coverage, padding_px, background=background)
    d_any = ndimage.distance_transform_edt(empty)
    d_clean, (iy, ix) = ndimage.distance_transform_edt(~clean, return_indices=True)
    far = empty & (d_any > footprint_px) & (d_any <= padding_px)
    out = near
    out[far] = values[iy[far], ix[far]]
    if background is not None:
        out[empty & (d_any > padding_px)] = background
    return out


def _dilate_owned(values, coverage, padding_px, crack, owner, background, footprint_px):
    """:func:`dilate_crack_free` with a chart per texel (see its ``owner``)."""
    from scipy import ndimage

    if owner.shape != coverage.shape:
        raise ValueError(f"owner: expected shape {coverage.shape} to match coverage, "
                         f"got {owner.shape}")
    out = values.copy()
    covered = coverage > 0
    empty = ~covered
    if not empty.any() or not covered.any():
        return out
    d_any, (iy, ix) = ndimage.distance_transform_edt(empty, return_indices=True)
    chart = np.where(owner >= 0, owner, owner[iy, ix])  # every texel's chart
    chart[covered] = owner[covered]
    zone = empty & (d_any <= padding_px)
    near = zone & (d_any <= min(footprint_px, padding_px))
    far = zone & ~near
    clean = covered & (crack <= 0)
    for where, source in ((near, covered), (far, clean)):
        if not where.any():
            continue
        sy, sx = _nearest_in_chart(source, chart, where)
        got = sy >= 0
        t = np.flatnonzero(where.ravel())
        out.reshape(-1, *out.shape[2:])[t[got]] = values[sy[got], sx[got]]
        if (~got).any():  # a chart with no crack-free texel: its nearest texel at all
            ny, nx = _nearest_in_chart(covered, chart, _mask_of(t[~got], where.shape))
            out.reshape(-1, *out.shape[2:])[t[~got]] = values[ny, nx]
    if background is not None:
        out[empty & (d_any > padding_px)] = background
    return out


def _mask_of(flat_idx, shape):
    m = np.zeros(shape, bool)
    m.ravel()[flat_idx] = True
    return m


def _nearest_in_chart(source, chart, targets):
    """For each target texel (row-major order), the nearest ``source`` texel of its own
    ``chart`` (rows, cols; −1 where the chart has none).  One global distance transform,
    then only the charts whose targets it answered with another chart's texel again, each
    within its own bounding box."""
    from scipy import ndimage

    t = np.flatnonzero(targets.ravel())
    if not source.any():
        return np.full(t.size, -1), np.full(t.size, -1)
    ty, tx = np.unravel_index(t, targets.shape)
    _, (iy, ix) = ndimage.distance_transform_edt(~source, return_indices=True)
    sy, sx = iy[ty, tx].copy(), ix[ty, tx].copy()
    want = chart[ty, tx]
    wrong = chart[sy, sx] != want
    for c in np.unique(want[wrong]):
        sel = np.flatnonzero(wrong & (want == c))
        own = source & (chart == c)
        if not own.any():
            sy[sel] = sx[sel] = -1
            continue
        oy, ox = np.nonzero(own)
        r0, r1 = min(oy.min(), ty[sel].min()), max(oy.max(), ty[sel].max()) + 1
        c0, c1 = min(ox.min(), tx[sel].min()), max(ox.max(), tx[sel].max()) + 1
        _, (by, bx) = ndimage.distance_transform_edt(~own[r0:r1, c0:c1], return_indices=True)
        sy[sel] = by[ty[sel] - r0, tx[sel] - c0] + r0
        sx[sel] = bx[ty[sel] - r0, tx[sel] - c0] + c0
    return sy, sx
