"""Quadric-error simplification of the output mesh (fast-simplification).

The pipeline order is simplify → unwrap → bake: fast-simplification knows only points
and triangles (it would break UV seams), so it runs on positions and faces alone and
the atlas is made afterwards (:mod:`baker.pipeline.unwrap`).
"""

from __future__ import annotations

import math

import numpy as np

from .meshcheck import checked_mesh

AREA_TOL = 1e-12  #: faces with area ≤ this × size² are degenerate (CrackMesh rejects them)
AGGRESSIVENESS = 7.0  #: fast-simplification's default ``agg``: quality over speed
CLUSTER_CELL = 0.7  #: cluster: grid cell side × the edge of target-many equilateral faces


def simplify(positions, faces, *, target_faces: int | None = None, ratio: float | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Reduce a triangle mesh to about ``target_faces`` faces by edge collapses.

    Parameters
    ----------
    positions : (N, 3) array_like of float — vertex positions.
    faces : (M, 3) array_like of int — triangles.
    target_faces : int, optional — the face count to reach (≥ 4).
    ratio : float, optional — the fraction of faces to keep, in (0, 1].  Exactly one of
        ``target_faces`` and ``ratio`` must be given.

    Returns
    -------
    positions : (N', 3) float64
    faces : (M', 3) int64 — about ``target_faces`` triangles (collapses stop a little
        above or below it); degenerate and duplicate faces and unused vertices removed.
        A mesh that already has ≤ the target is returned unchanged (as copies).

    Notes
    -----
    Garland & Heckbert quadrics as implemented by fast-simplification (Sp4cerat's
    Fast-Quadric-Mesh-Simplification).  The output is deterministic: the same input
    gives bit-identical arrays.
    """
    pos, fcs = checked_mesh(positions, faces, "positions", "faces")
    M = fcs.shape[0]
    target = _target(M, target_faces, ratio)
    if M <= target:
        return pos.copy(), fcs.copy()

    import fast_simplification

    reduction = 1.0 - target / M
    p2, f2 = fast_simplification.simplify(pos, fcs.astype(np.int32), target_reduction=reduction,
                                          agg=AGGRESSIVENESS)
    return clean(np.asarray(p2, dtype=np.float64), np.asarray(f2, dtype=np.int64))


def cluster(positions: np.ndarray, faces: np.ndarray, target_faces: int
            ) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: merge the vertices in each cell of a grid sized for about
    ``target_faces`` equilateral faces (each cell's vertices at their mean).

    The fallback when edge collapses stall: fast-simplification refuses collapses that
    would flip a face, and on CSG results and CAD fans of long thin triangles that stops
    it at several times the target (boolean.glb: 3,108 of 600; a 43k-face gear: 10,627).
    Clustering always reaches the size, at the price of faces that collapse (dropped by
    :func:`baker.pipeline.repair.repair`, which also cuts the edges it makes
    non-manifold); the simulation mesh is lifted back onto the input surface anyway.

    Returns positions (N', 3) float64 and faces (M', 3) int64 (degenerate ones included:
    repair them).
    """
    pos, fcs = checked_mesh(positions, faces)
    p = pos[fcs]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    # a cell side of 0.7 equilateral edges gives about the target after collapses
    cell = CLUSTER_CELL * math.sqrt(4.0 * area / (math.sqrt(3.0) * max(target_faces, 4)))
    key = np.floor((pos - pos.min(axis=0)) / cell).astype(np.int64)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.ravel()
    n = int(inv.max()) + 1
    rep = np.zeros((n, 3))
    np.add.at(rep, inv, pos)
    rep /= np.bincount(inv, minlength=n)[:, None]
    return rep, inv[fcs]


def _target(M: int, target_faces, ratio) -> int:
    if (target_faces is None) == (ratio is None):
        raise ValueError("simplify: expected exactly one of target_faces and ratio, got "
                         f"target_faces={target_faces!r}, ratio={ratio!r}")
    if target_faces is not None:
        if isinstance(target_faces, bool) or not isinstance(target_faces, (int, np.integer)):
            raise ValueError(f"target_faces: expected an int, got {target_faces!r}")
        if target_faces < 4:
            raise ValueError(f"target_faces: expected ≥ 4, got {target_faces}")
        return int(target_faces)
    r = float(ratio)
    if not (0.0 < r <= 1.0):
        raise ValueError(f"ratio: expected a fraction of faces to keep in (0, 1], got {ratio!r}")
    return max(4, math.ceil(r * M))


def clean(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop degenerate faces (repeated index or area ≤ AREA_TOL × size²), duplicate faces
    (same vertex set; the first is kept) and unused vertices (order kept).

    Parameters
    ----------
    positions : (N, 3) float64; faces : (M, 3) int64.

    Returns
    -------
    positions (N', 3) float64, faces (M', 3) int64.
    """
    pos, fcs = positions, faces
    rep = (fcs[:, 0] == fcs[:, 1]) | (fcs[:, 1] == fcs[:, 2]) | (fcs[:, 0] == fcs[:, 2])
    ext = float(np.ptp(pos, axis=0).max()) if pos.shape[0] else 1.0
    size = ext if ext > 0 else 1.0
    p = pos[fcs]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    fcs = fcs[~(rep | (area <= AREA_TOL * size * size))]
    if fcs.shape[0]:
        _, first = np.unique(np.sort(fcs, axis=1), axis=0, return_index=True)
        fcs = fcs[np.sort(first)]
    used = np.zeros(pos.shape[0], bool)
    used[fcs.ravel()] = True
    remap = np.cumsum(used) - 1
    return np.ascontiguousarray(pos[used]), np.ascontiguousarray(remap[fcs], dtype=np.int64)
