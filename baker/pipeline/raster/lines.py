"""Anti-aliased line segments of a given width, drawn as triangles through
:func:`~baker.pipeline.raster.triangles.rasterize` (thin crack lines)."""

from __future__ import annotations

import math

import numpy as np

from .triangles import (Raster, check_index, check_supersample, check_uv, rasterize,
                        resolution_hw)

#: Polygon used for round line caps (a 12-gon with the disc's area).
ROUND_CAP_SIDES = 12


def _line_triangles(p: np.ndarray, segments: np.ndarray, width: float, caps: str):
    """Triangles (T, 3, 2) in output-texel units covering the segments ``p[segments]``,
    and (T,) the segment each belongs to (a round cap: the first segment at its point)."""
    a, b = p[segments[:, 0]], p[segments[:, 1]]
    d = b - a
    length = np.linalg.norm(d, axis=1)
    ok = length > 0.0
    t = np.zeros_like(d)
    t[ok] = d[ok] / length[ok, None]
    n = np.stack([-t[:, 1], t[:, 0]], axis=1)
    half = 0.5 * width
    if caps == "square":
        a, b = a - t * half, b + t * half
    a, b, n = a[ok], b[ok], n[ok] * half
    seg = np.nonzero(ok)[0]
    quads = [np.stack([a - n, a + n, b + n], axis=1), np.stack([a - n, b + n, b - n], axis=1)]
    tris = np.concatenate(quads, axis=0) if a.shape[0] else np.zeros((0, 3, 2))
    owner = np.concatenate([seg, seg])
    if caps == "round" and segments.shape[0]:
        points, first = np.unique(segments.ravel(), return_index=True)
        centres = p[points]
        k = ROUND_CAP_SIDES
        # circumradius of the regular k-gon whose area equals the disc's
        r = half * math.sqrt(2.0 * math.pi / (k * math.sin(2.0 * math.pi / k)))
        ang = 2.0 * math.pi * np.arange(k) / k
        ring = r * np.stack([np.cos(ang), np.sin(ang)], axis=1)           # (k, 2)
        fan = np.stack([np.zeros(k - 2, np.int64), np.arange(1, k - 1), np.arange(2, k)], axis=1)
        discs = centres[:, None, None, :] + ring[fan][None]                # (P, k-2, 3, 2)
        tris = np.concatenate([tris, discs.reshape(-1, 3, 2)], axis=0)
        owner = np.concatenate([owner, np.repeat(first // 2, k - 2)])
    return tris, owner


def rasterize_lines(uv, segments, resolution, width_px: float, *, supersample: int = 4,
                    caps: str = "round", tile_size: int | None = None) -> np.ndarray:
    """Anti-aliased coverage of line segments of a given width (for thin crack lines).

    Each segment becomes a quad (two triangles) expanded by ``width_px / 2`` on either side
    in texel space, optionally with caps, drawn through :func:`rasterize`; overlapping
    pieces (joints, crossings) are a union, not a sum.

    Parameters
    ----------
    uv : array_like
        (K, 2) float endpoint coordinates (glTF: (0, 0) top-left, v down).
    segments : array_like
        (S, 2) int endpoint indices into ``uv``.
    resolution : int or (int, int)
        Output size, an int or ``(H, W)`` in texels.
    width_px : float
        Full line width in output texels (> 0).  Lines narrower than one sample
        (``width_px · supersample < 1``) can break up; raise ``supersample`` for them.
    supersample : int, optional
        Samples per texel edge (default 4, i.e. 16 coverage levels).
    caps : {"round", "square", "butt"}, optional
        End caps: a disc of the line's width at every endpoint (default; joins polylines
        smoothly), a half-width extension, or none.  Zero-length segments draw only their
        caps.
    tile_size : int, optional
        As for :func:`rasterize`.

    Returns
    -------
    numpy.ndarray
        (H, W) float32 coverage in [0, 1].
    """
    segments = check_index(segments, check_uv(uv).shape[0], 2, "segments")
    ones = np.ones((segments.shape[0], 1), np.float32)
    return rasterize_line_values(uv, segments, ones, resolution, width_px,
                                 supersample=supersample, caps=caps,
                                 tile_size=tile_size).coverage


def rasterize_line_values(uv, segments, values, resolution, width_px: float, *,
                          supersample: int = 4, caps: str = "round",
                          tile_size: int | None = None, owner=None, prior=None) -> Raster:
    """:func:`rasterize_lines` with a value per segment: ``values`` (S, C) float; returns
    the :class:`~baker.pipeline.raster.triangles.Raster` (the mean value over each
    texel's covered samples, and the coverage).  A round cap at a point shared by
    several segments carries the first one's value.  ``owner`` (S,) and ``prior``: as for
    :func:`rasterize`, per segment (a line of one chart does not enter another's texels)."""
    uv = check_uv(uv)
    segments = check_index(segments, uv.shape[0], 2, "segments")
    values = np.asarray(values, np.float32)
    if values.ndim != 2 or values.shape[0] != segments.shape[0]:
        raise ValueError(f"values: expected an ({segments.shape[0]}, C) array, one row per "
                         f"segment, got shape {values.shape}")
    h, w = resolution_hw(resolution)
    if not (np.isfinite(width_px) and width_px > 0):
        raise ValueError(f"width_px: expected a positive width in texels, got {width_px!r}")
    if caps not in ("round", "square", "butt"):
        raise ValueError(f"caps: expected 'round', 'square' or 'butt', got {caps!r}")
    scale = np.array([w, h], np.float64)
    tris, owner_idx = _line_triangles(uv * scale, segments, float(width_px), caps)
    seg_owner = None
    if owner is not None:
        seg_owner = np.asarray(owner)
        if seg_owner.shape != (segments.shape[0],):
            raise ValueError(f"owner: expected ({segments.shape[0]},) ids, one per segment, "
                             f"got shape {seg_owner.shape}")
    if tris.shape[0] == 0:
        check_supersample(supersample)
        own = None
        if seg_owner is not None:
            own = np.full((h, w), -1, np.int64) if prior is None else \
                np.asarray(prior, np.int64).copy()
        return Raster(np.zeros((h, w, values.shape[1]), np.float32),
                      np.zeros((h, w), np.float32), own)
    tri_uv = (tris / scale).reshape(-1, 2)
    attrs = np.repeat(values[owner_idx], 3, axis=0)
    tri_faces = np.arange(tri_uv.shape[0], dtype=np.int64).reshape(-1, 3)
    return rasterize(tri_uv, attrs, tri_faces, (h, w), supersample=supersample,
                     tile_size=tile_size,
                     owner=None if seg_owner is None else seg_owner[owner_idx],
                     prior=prior)
