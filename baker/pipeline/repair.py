"""Mesh repairs the loader applies to every input: weld duplicate vertices (STL files are
triangle soups), drop degenerate and duplicate faces and unused vertices, and count each
repair instead of printing it.

Welding merges vertices whose positions (and, when the mesh has UVs, texture
coordinates) agree to within :data:`WELD_TOL`; UV seams therefore survive.
"""

from __future__ import annotations

import numpy as np

WELD_TOL = 1e-9  #: weld grid × bbox size: exporters write shared corners bit-identical
UV_WELD_TOL = 1e-9  #: weld grid for texture coordinates (absolute, uv is in [0, 1])
AREA_TOL = 1e-12  #: zero-area faces: area ≤ this × size², the threshold CrackMesh rejects


def repair(positions: np.ndarray, faces: np.ndarray, uv: np.ndarray | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, dict[str, int]]:
    """Weld duplicate vertices, drop degenerate and duplicate faces and unused vertices.

    Parameters
    ----------
    positions : (N, 3) float64 — finite positions.
    faces : (M, 3) int64 — triangles.
    uv : (N, 2) float64 or None — when given, vertices are welded only where both the
        position and the uv agree (UV seams are kept).

    Returns
    -------
    positions (N', 3) float64, faces (M', 3) int64, uv (N', 2) or None, and the repair
    counts ``welded_vertices``, ``degenerate_faces``, ``duplicate_faces``,
    ``unused_vertices``.  A welded vertex keeps its first occurrence's exact values;
    surviving faces keep their order.
    """
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    fcs = np.ascontiguousarray(faces, dtype=np.int64)
    size = _size(pos)
    # -- weld on a grid of WELD_TOL × size (and UV_WELD_TOL in uv)
    key = _quantize(pos, WELD_TOL * size)
    if uv is not None:
        key = np.column_stack([key, _quantize(uv, UV_WELD_TOL)])
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(first, kind="stable")  # new ids in order of first occurrence
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    keep_v = first[order]
    welded = pos.shape[0] - keep_v.size
    pos = pos[keep_v]
    uv = None if uv is None else np.ascontiguousarray(uv[keep_v], dtype=np.float64)
    fcs = rank[inverse][fcs]
    # -- degenerate faces: a repeated index or (near-)zero area
    rep = (fcs[:, 0] == fcs[:, 1]) | (fcs[:, 1] == fcs[:, 2]) | (fcs[:, 0] == fcs[:, 2])
    p = pos[fcs]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    degen = rep | (area <= AREA_TOL * size * size)
    fcs = fcs[~degen]
    # -- duplicate faces: the same three vertices (either winding); keep the first
    dup = np.zeros(fcs.shape[0], bool)
    if fcs.shape[0]:
        _, firstf = np.unique(np.sort(fcs, axis=1), axis=0, return_index=True)
        dup[:] = True
        dup[firstf] = False
        fcs = fcs[~dup]
    # -- unused vertices
    used = np.zeros(pos.shape[0], bool)
    used[fcs.ravel()] = True
    remap = np.cumsum(used) - 1
    unused = int((~used).sum())
    pos = pos[used]
    uv = None if uv is None else uv[used]
    fcs = remap[fcs].astype(np.int64)
    repairs = {"welded_vertices": int(welded), "degenerate_faces": int(degen.sum()),
               "duplicate_faces": int(dup.sum()), "unused_vertices": unused}
    return pos, fcs, uv, repairs


def _quantize(x: np.ndarray, step: float) -> np.ndarray:
    """Grid cell (int64) of every row of x, cells ``step`` wide from the minimum corner
    (coarser only when the range would not fit 2**52 cells)."""
    if x.shape[0] == 0:
        return np.zeros(x.shape, np.int64)
    lo = x.min(axis=0)
    step = max(step, float(np.ptp(x, axis=0).max()) / 2.0**52)
    return np.round((x - lo) / step).astype(np.int64)


def _size(pos: np.ndarray) -> float:
    """Largest bounding-box extent (1 for a point-sized mesh)."""
    if pos.shape[0] == 0:
        return 1.0
    ext = float(np.ptp(pos, axis=0).max())
    return ext if ext > 0 else 1.0
