"""Anti-aliased line segments of a given width, drawn as triangles through
:func:`~baker.pipeline.raster.triangles.rasterize` (thin crack lines)."""

from __future__ import annotations

import math

import numpy as np

from .triangles import check_index, check_supersample, check_uv, rasterize, resolution_hw

#: Polygon used for round line caps (a 12-gon with the disc's area).
ROUND_CAP_SIDES = 12


def _line_triangles(p: np.ndarray, segments: np.ndarray, width: float, caps: str):
    """Triangles (T, 3, 2) in output-texel units covering the segments ``p[segments]``."""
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
    quads = [np.stack([a - n, a + n, b + n], axis=1), np.stack([a - n, b + n, b - n], axis=1)]
    tris = np.concatenate(quads, axis=0) if a.shape[0] else np.zeros((0, 3, 2))
    if caps == "round" and segments.shape[0]:
        centres = p[np.unique(segments.ravel())]
        k = ROUND_CAP_SIDES
        # circumradius of the regular k-gon whose area equals the disc's
        r = half * math.sqrt(2.0 * math.pi / (k * math.sin(2.0 * math.pi / k)))
        ang = 2.0 * math.pi * np.arange(k) / k
        ring = r * np.stack([np.cos(ang), np.sin(ang)], axis=1)           # (k, 2)
        fan = np.stack([np.zeros(k - 2, np.int64), np.arange(1, k - 1), np.arange(2, k)], axis=1)
        discs = centres[:, None, None, :] + ring[fan][None]                # (P, k-2, 3, 2)
        tris = np.concatenate([tris, discs.reshape(-1, 3, 2)], axis=0)
    return tris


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
    uv = check_uv(uv)
    segments = check_index(segments, uv.shape[0], 2, "segments")
    h, w = resolution_hw(resolution)
    if not (np.isfinite(width_px) and width_px > 0):
        raise ValueError(f"width_px: expected a positive width in texels, got {width_px!r}")
    if caps not in ("round", "square", "butt"):
        raise ValueError(f"caps: expected 'round', 'square' or 'butt', got {caps!r}")
    scale = np.array([w, h], np.float64)
    tris = _line_triangles(uv * scale, segments, float(width_px), caps)
    if tris.shape[0] == 0:
        check_supersample(supersample)
        return np.zeros((h, w), np.float32)
    tri_uv = (tris / scale).reshape(-1, 2)
    ones = np.ones((tri_uv.shape[0], 1), np.float32)
    tri_faces = np.arange(tri_uv.shape[0], dtype=np.int64).reshape(-1, 3)
    return rasterize(tri_uv, ones, tri_faces, (h, w), supersample=supersample,
                     tile_size=tile_size).coverage
