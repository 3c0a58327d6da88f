"""The separation tensor ζ per node (Eq. 3) and its largest eigenpair.

Iben & O'Brien 2009, §3.4, after O'Brien & Hodgins 1999.

Each element's stress is split into tensile and compressive parts
``σ = σ⁺ + σ⁻`` (positive / negative eigenvalues).  Eq. 1 applied to each part gives the
element forces ``f⁺`` and ``f⁻`` on the element's nodes, and per node

    ζ = ½ ( −m(Σ f⁺) + Σ m(f⁺) + m(Σ f⁻) − Σ m(f⁻) ),      m(v) = v vᵀ / |v|     (Eq. 3)

a symmetric 3×3 tensor in world coordinates.  The node fails when its largest
eigenvalue ``v⁺`` exceeds the toughness τ; the crack plane has normal ``n̂⁺``.

Resolution independence (a choice the paper leaves open).  Forces are stress × length
(Eq. 1: A·|G| ∼ h), so the raw ``v⁺`` of the same stress field halves when the mesh is
refined twice as finely, and a fixed τ would depend on the triangle count.  We therefore
divide ζ by the node's length scale ``ℓ_n = Σ_f A_f |G_fn|`` (half the perimeter of the
node's one-ring for an interior node, the same quantity for boundary nodes).  Then τ is
in stress units: under uniform isotropic tension ``c`` a node of a regular mesh has
``v⁺/ℓ = c/4`` whether it lies in the interior or on a free boundary, at any resolution.
The optional per-node ``scale`` multiplies ζ (curvature weighting, §4.2.3) and the
per-node ``residual`` (Eq. 14, stored in the same normalised units) is added last.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .geometry import _sym2_eig


@nb.njit(cache=True)
def _add_m(acc, v, x, y, z):
    """acc[v] += m(f) for f = (x, y, z): outer product divided by length (packed 6)."""
    n = np.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        return
    inv = 1.0 / n
    acc[v, 0] += x * x * inv
    acc[v, 1] += y * y * inv
    acc[v, 2] += z * z * inv
    acc[v, 3] += x * y * inv
    acc[v, 4] += y * z * inv
    acc[v, 5] += x * z * inv


@nb.njit(cache=True, fastmath=True)
def separation_tensors(faces, W, stress, n_vertices, scale, residual, zeta, lam):
    """ζ (Eq. 3) normalised by ℓ_n, plus residual, and its largest eigenvalue per node.

    Parameters
    ----------
    faces : (M, 3) int64; W : (M, 13) packed G, F, area; stress : (M, 3) packed.
    n_vertices : int
    scale : (≥N,) float64 or None — per-node multiplier of ζ (§4.2.3).
    residual : (≥N, 6) float64 — Eq. 14 residual tensors (packed xx, yy, zz, xy, yz, xz).
    zeta : (≥N, 6) float64 — output, packed like ``residual``.
    lam : (≥N,) float64 — output, largest eigenvalue ``v⁺`` of ζ (stress units).
    """
    N = n_vertices
    sp = np.zeros((N, 3))
    sm = np.zeros((N, 3))
    mp = np.zeros((N, 6))
    mm = np.zeros((N, 6))
    ell = np.zeros(N)
    for f in range(faces.shape[0]):
        l1, l2, c, s = _sym2_eig(stress[f, 0], stress[f, 1], stress[f, 2])
        # σ⁺ and σ⁻ in the element frame (eigenvectors (c, s) and (−s, c)).
        p1 = max(l1, 0.0)
        p2 = max(l2, 0.0)
        n1 = min(l1, 0.0)
        n2 = min(l2, 0.0)
        tp11 = p1 * c * c + p2 * s * s
        tp22 = p1 * s * s + p2 * c * c
        tp12 = (p1 - p2) * c * s
        tn11 = n1 * c * c + n2 * s * s
        tn22 = n1 * s * s + n2 * c * c
        tn12 = (n1 - n2) * c * s
        a = W[f, 12]
        for i in range(3):
            v = faces[f, i]
            gi0 = W[f, 2 * i]
            gi1 = W[f, 2 * i + 1]
            ell[v] += a * np.sqrt(gi0 * gi0 + gi1 * gi1)
            # f = −A F σ G_iᵀ  (Eq. 1) for σ⁺ and σ⁻
            w0 = tp11 * gi0 + tp12 * gi1
            w1 = tp12 * gi0 + tp22 * gi1
            x = -a * (W[f, 6] * w0 + W[f, 7] * w1)
            y = -a * (W[f, 8] * w0 + W[f, 9] * w1)
            z = -a * (W[f, 10] * w0 + W[f, 11] * w1)
            sp[v, 0] += x
            sp[v, 1] += y
            sp[v, 2] += z
            _add_m(mp, v, x, y, z)
            w0 = tn11 * gi0 + tn12 * gi1
            w1 = tn12 * gi0 + tn22 * gi1
            x = -a * (W[f, 6] * w0 + W[f, 7] * w1)
            y = -a * (W[f, 8] * w0 + W[f, 9] * w1)
            z = -a * (W[f, 10] * w0 + W[f, 11] * w1)
            sm[v, 0] += x
            sm[v, 1] += y
            sm[v, 2] += z
            _add_m(mm, v, x, y, z)
    for v in range(N):
        for k in range(6):
            zeta[v, k] = 0.0
        # ζ = ½(−m(Σf⁺) + Σm(f⁺) + m(Σf⁻) − Σm(f⁻))
        _add_m(zeta, v, sp[v, 0], sp[v, 1], sp[v, 2])
        for k in range(6):
            zeta[v, k] = -zeta[v, k] + mp[v, k] - mm[v, k]
        _add_m(zeta, v, sm[v, 0], sm[v, 1], sm[v, 2])
        inv = 0.0 if ell[v] == 0.0 else 0.5 / ell[v]
        if scale is not None:
            inv *= scale[v]
        for k in range(6):
            zeta[v, k] = zeta[v, k] * inv + residual[v, k]
        lam[v] = sym3_max_eigenvalue(zeta[v])


@nb.njit(cache=True)
def sym3_max_eigenvalue(z):
    """Largest eigenvalue of a packed symmetric 3×3 (xx, yy, zz, xy, yz, xz).

    Closed form (trigonometric solution of the characteristic cubic).
    """
    a, b, c, d, e, f = z[0], z[1], z[2], z[3], z[4], z[5]
    p1 = d * d + e * e + f * f
    q = (a + b + c) / 3.0
    if p1 <= 1e-30 * (a * a + b * b + c * c) or p1 == 0.0:
        return max(a, max(b, c))
    p2 = (a - q) ** 2 + (b - q) ** 2 + (c - q) ** 2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    if p == 0.0:
        return q
    ip = 1.0 / p
    b00 = (a - q) * ip
    b11 = (b - q) * ip
    b22 = (c - q) * ip
    b01 = d * ip
    b12 = e * ip
    b02 = f * ip
    detb = (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
            + b02 * (b01 * b12 - b11 * b02))
    r = 0.5 * detb
    if r <= -1.0:
        phi = np.pi / 3.0
    elif r >= 1.0:
        phi = 0.0
    else:
        phi = np.arccos(r) / 3.0
    return q + 2.0 * p * np.cos(phi)


@nb.njit(cache=True)
def sym3_eigenvector(z, lam):
    """Unit eigenvector of packed symmetric 3×3 ``z`` for its eigenvalue ``lam``.

    Takes the largest cross product of two rows of ``z − lam I``; when the eigenvalue
    is repeated (all cross products vanish) any vector orthogonal to the largest row
    is an eigenvector, and a deterministic one is returned.
    """
    r0 = np.array([z[0] - lam, z[3], z[5]])
    r1 = np.array([z[3], z[1] - lam, z[4]])
    r2 = np.array([z[5], z[4], z[2] - lam])
    c01 = np.cross(r0, r1)
    c02 = np.cross(r0, r2)
    c12 = np.cross(r1, r2)
    n01 = np.dot(c01, c01)
    n02 = np.dot(c02, c02)
    n12 = np.dot(c12, c12)
    scale = max(np.dot(r0, r0), max(np.dot(r1, r1), np.dot(r2, r2)))
    best = max(n01, max(n02, n12))
    if best > 1e-20 * scale * scale and best > 0.0:
        if n01 == best:
            v = c01
        elif n02 == best:
            v = c02
        else:
            v = c12
        return v / np.sqrt(best)
    # Repeated eigenvalue: orthogonal to the dominant row.
    n0, n1, n2 = np.dot(r0, r0), np.dot(r1, r1), np.dot(r2, r2)
    r = r0 if (n0 >= n1 and n0 >= n2) else (r1 if n1 >= n2 else r2)
    if np.dot(r, r) == 0.0:
        return np.array([1.0, 0.0, 0.0])
    ax = np.array([1.0, 0.0, 0.0])
    if abs(r[0]) > abs(r[1]) and abs(r[0]) > abs(r[2]):
        ax = np.array([0.0, 1.0, 0.0])
    v = np.cross(r, ax)
    return v / np.sqrt(np.dot(v, v))


def unpack_sym3(z: np.ndarray) -> np.ndarray:
    """Packed (…, 6) → full (…, 3, 3) symmetric tensors."""
    out = np.empty(z.shape[:-1] + (3, 3))
    out[..., 0, 0] = z[..., 0]
    out[..., 1, 1] = z[..., 1]
    out[..., 2, 2] = z[..., 2]
    out[..., 0, 1] = out[..., 1, 0] = z[..., 3]
    out[..., 1, 2] = out[..., 2, 1] = z[..., 4]
    out[..., 0, 2] = out[..., 2, 0] = z[..., 5]
    return out


def pack_outer(n: np.ndarray, scale: float) -> np.ndarray:
    """``scale · n nᵀ`` packed (6,) for a unit 3-vector ``n`` (m(n̂) of Eq. 14)."""
    x, y, z = n
    return scale * np.array([x * x, y * y, z * z, x * y, y * z, x * z])
