"""Per-element geometry: local frames, areas and the barycentric basis β.

Iben & O'Brien 2009, §3.3 (Eq. 2) and §4.3 (β conditioning).

Every triangle carries an orthonormal in-plane frame ``E = [e1 e2]`` (3×2, world
coordinates).  Its nodes have local 2-D coordinates ``m_j = Eᵀ (p_j − p_1)`` and the
barycentric basis is ``β = [[m_1 m_2 m_3], [1 1 1]]⁻¹`` (Eq. 2).  Only the first two
columns of β, written ``G = β[:, :2]`` (3×2, units 1/length), enter the forces (Eq. 1)
and the strain (Eq. 7): row ``j`` of ``G`` is the in-plane gradient of the barycentric
function of node ``j``.  ``F = Σ_j p_j G_jᵀ`` (3×2, Eq. 7 evaluated at the rest
positions) is the deformation gradient; it equals ``E`` for an unconditioned element.

Design choices (the paper leaves them open):

* The frame of an input triangle follows the paper (``e1`` along ``p2 − p1``).  A child
  produced by splitting a triangle *inherits its parent's frame* instead: both lie in the
  same plane, every orthonormal in-plane basis gives the same physics, and inheriting
  means the stress tensor is copied exactly, never rotated.
* β conditioning (§4.3) clamps the singular values of ``G`` rather than of the full
  3×3 β: the third column of β is dimensionless while the first two scale as
  1/length, so clamping the full matrix would behave differently at different mesh
  scales.  Clamping ``G = U S Vᵀ`` keeps ``U``, whose columns are orthogonal to
  (1, 1, 1), so ``Σ_j G_j = 0`` still holds and element forces still sum to zero.
  The threshold is ``beta_clamp_factor`` × the mean singular value of the input
  triangles' ``G``.  Elements created by cracking are clamped, as in the paper; with
  ``CrackMesh(condition_input=True)`` (the baker's choice) input slivers above the
  threshold are too: a simplified-then-refined mesh has some, and one sliver would
  otherwise set a tiny stable Δt for the whole mesh.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .periodic import min_image as _min_image

# Below this squared area (relative to the squared edge lengths) a triangle is degenerate.
DEGENERATE_REL_AREA = 1e-14


@nb.njit(cache=True)
def _frame_from_edges(p1, p2, p3, E):
    """Paper's frame (§3.3): e1 along p2−p1, e2 in-plane, right-handed with the normal."""
    a = p2 - p1
    b = p3 - p1
    la = np.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    n = np.cross(a, b)
    ln = np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
    e1 = a / la
    nn = n / ln
    e2 = np.cross(nn, e1)
    for r in range(3):
        E[r, 0] = e1[r]
        E[r, 1] = e2[r]


@nb.njit(cache=True)
def _element(p1, p2, p3, E, clamp, G, F):
    """β (Eq. 2) in frame E, optional singular-value clamp, F (Eq. 7). Returns area.

    Fills G (3×2) and F (3×2) in place.
    """
    m = np.zeros((3, 2))
    for r in range(3):
        d2 = p2[r] - p1[r]
        d3 = p3[r] - p1[r]
        m[1, 0] += E[r, 0] * d2
        m[1, 1] += E[r, 1] * d2
        m[2, 0] += E[r, 0] * d3
        m[2, 1] += E[r, 1] * d3
    # Eq. 2: β = [[m1x m2x m3x], [m1y m2y m3y], [1 1 1]]⁻¹ ; closed form of the inverse.
    # With m1 = 0, det = m2x*m3y - m3x*m2y = 2·(signed area).
    det = m[1, 0] * m[2, 1] - m[2, 0] * m[1, 1]
    area = 0.5 * abs(det)
    inv = 1.0 / det
    # Rows of G are the gradients of the barycentric functions.
    G[1, 0] = m[2, 1] * inv
    G[1, 1] = -m[2, 0] * inv
    G[2, 0] = -m[1, 1] * inv
    G[2, 1] = m[1, 0] * inv
    G[0, 0] = -G[1, 0] - G[2, 0]
    G[0, 1] = -G[1, 1] - G[2, 1]
    if clamp > 0.0:
        _clamp_singular_values(G, clamp)
    # F = Σ_j p_j G_jᵀ (Eq. 7 at rest), using offsets from p1 since Σ_j G_j = 0.
    for r in range(3):
        d2 = p2[r] - p1[r]
        d3 = p3[r] - p1[r]
        F[r, 0] = d2 * G[1, 0] + d3 * G[2, 0]
        F[r, 1] = d2 * G[1, 1] + d3 * G[2, 1]
    return area


@nb.njit(cache=True)
def _sym2_eig(a, b, c):
    """Eigen-decomposition of [[a, c], [c, b]] → (l1, l2, cos, sin), l1 ≥ l2, vector 1."""
    h = 0.5 * (a - b)
    r = np.sqrt(h * h + c * c)
    m = 0.5 * (a + b)
    if r == 0.0:
        return m, m, 1.0, 0.0
    # Eigenvector of l1 = m + r: (h + r, c) or (c, r - h), pick the better conditioned.
    if h >= 0.0:
        x, y = h + r, c
    else:
        x, y = c, r - h
    nrm = np.sqrt(x * x + y * y)
    return m + r, m - r, x / nrm, y / nrm


@nb.njit(cache=True)
def _clamp_singular_values(G, thr):
    """Replace singular values of G (3×2) above thr by thr (§4.3), in place."""
    # GᵀG = V S² Vᵀ; G' = G V diag(min(s, thr)/s) Vᵀ.
    a = G[0, 0] ** 2 + G[1, 0] ** 2 + G[2, 0] ** 2
    b = G[0, 1] ** 2 + G[1, 1] ** 2 + G[2, 1] ** 2
    c = G[0, 0] * G[0, 1] + G[1, 0] * G[1, 1] + G[2, 0] * G[2, 1]
    l1, l2, cs, sn = _sym2_eig(a, b, c)
    s1 = np.sqrt(max(l1, 0.0))
    s2 = np.sqrt(max(l2, 0.0))
    if s1 <= thr:
        return
    f1 = thr / s1
    f2 = 1.0 if s2 <= thr else thr / s2
    # M = V diag(f1, f2) Vᵀ with V = [[cs, -sn], [sn, cs]]
    m00 = f1 * cs * cs + f2 * sn * sn
    m11 = f1 * sn * sn + f2 * cs * cs
    m01 = (f1 - f2) * cs * sn
    for j in range(3):
        g0 = G[j, 0]
        g1 = G[j, 1]
        G[j, 0] = g0 * m00 + g1 * m01
        G[j, 1] = g0 * m01 + g1 * m11


# Packed per-face element data, one row per face (one memory stream for the kernels):
# columns 0–5 hold G row-major (G[j, k] at 2j + k), 6–11 hold F (F[r, k] at 6 + 2r + k),
# 12 the area.
W_G, W_F, W_AREA, W_COLS = 0, 6, 12, 13


def update_elements(pos, faces, idx, E, W, clamp_mask, clamp, init_frame, period=None):
    """Recompute geometry of the faces in ``idx`` in place.

    Parameters
    ----------
    pos : (N, 3) float64 — vertex positions.
    faces : (M, 3) int64 — counter-clockwise vertex indices.
    idx : (K,) int64 — faces to update.
    E : (M, 3, 2) float64 — frames; written only where ``init_frame`` is true.
    W : (M, 13) float64 — packed G (β[:, :2], 1/length), F and area (length²).
    clamp_mask : (M,) bool — which faces get β conditioning.
    clamp : float — singular-value threshold (1/length).
    init_frame : bool — compute the paper's frame (input faces) or keep the stored one.
    period : (Lx, Ly) or None — on a periodic domain (:mod:`sim.periodic`) the corners
        are taken at their minimum image relative to corner 0, so faces crossing the
        tile's border get their true shape; everything downstream (relaxation,
        separation) sees only W.
    """
    per = np.zeros(2) if period is None else np.asarray(period, dtype=np.float64)
    _update_elements(pos, faces, idx, E, W, clamp_mask, clamp, init_frame, per)


@nb.njit(cache=True)
def _min_image_corner(p1, p, period):
    q = p.copy()
    for r in range(2):
        q[r] -= period[r] * np.round((p[r] - p1[r]) / period[r])
    return q


@nb.njit(cache=True)
def _update_elements(pos, faces, idx, E, W, clamp_mask, clamp, init_frame, period):
    G = np.empty((3, 2))
    F = np.empty((3, 2))
    periodic = period[0] > 0.0
    for k in range(idx.shape[0]):
        f = idx[k]
        p1 = pos[faces[f, 0]]
        p2 = pos[faces[f, 1]]
        p3 = pos[faces[f, 2]]
        if periodic:
            p2 = _min_image_corner(p1, p2, period)
            p3 = _min_image_corner(p1, p3, period)
        if init_frame:
            _frame_from_edges(p1, p2, p3, E[f])
        thr = clamp if clamp_mask[f] else 0.0
        W[f, W_AREA] = _element(p1, p2, p3, E[f], thr, G, F)
        for j in range(3):
            for c in range(2):
                W[f, W_G + 2 * j + c] = G[j, c]
                W[f, W_F + 2 * j + c] = F[j, c]


def singular_values(G: np.ndarray) -> np.ndarray:
    """Singular values of each ``G`` (…, 3, 2) → (…, 2), descending."""
    return np.linalg.svd(G, compute_uv=False)


def triangle_areas(pos: np.ndarray, faces: np.ndarray, period=None) -> np.ndarray:
    """Areas (M,) of triangles ``faces`` (M, 3) over ``pos`` (N, 3) (minimum-image edges
    with ``period``, :mod:`sim.periodic`)."""
    a = _min_image(pos[faces[:, 1]] - pos[faces[:, 0]], period)
    b = _min_image(pos[faces[:, 2]] - pos[faces[:, 0]], period)
    return 0.5 * np.linalg.norm(np.cross(a, b), axis=1)


def mean_edge_length(pos: np.ndarray, faces: np.ndarray, period=None) -> float:
    """Mean length of the face edges (each interior edge counted twice)."""
    e = _min_image(pos[np.roll(faces, -1, axis=1)] - pos[faces], period)
    return float(np.linalg.norm(e, axis=2).mean())

