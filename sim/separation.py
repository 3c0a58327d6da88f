"""The separation tensor ζ per node (Eq. 3) and its largest eigenpair.

Iben & O'Brien 2009, §3.4, after O'Brien & Hodgins 1999.

Each element's stress is split into tensile and compressive parts
``σ = σ⁺ + σ⁻`` (positive / negative eigenvalues).  Eq. 1 applied to each part gives the
element forces ``f⁺`` and ``f⁻`` on the element's nodes, and per node

    ζ = ½ ( −m(Σ f⁺) + Σ m(f⁺) + m(Σ f⁻) − Σ m(f⁻) ),      m(v) = v vᵀ / |v|     (Eq. 3)

a symmetric 3×3 tensor in world coordinates.  The node fails when its largest
eigenvalue ``v⁺`` exceeds the toughness τ; the crack plane has normal ``n̂⁺``.

Normalisation (a choice the paper leaves open).  Forces are stress × length (Eq. 1:
A·|G| ∼ h), so the raw ``v⁺`` of one stress field halves when the mesh is refined twice
as finely, and it also depends on the shape of each node's fan: under the same
isotropic tension a node whose incident elements all point one way gets up to twice the
``v⁺`` of a node with an even fan, so on an unstructured mesh cracks would start where
the *mesh* is irregular rather than where the stress is high.  We divide ζ by the fan's
own response to unit isotropic tension, ``κ_n = λ_max(T_n)`` with

    T_n = ½ Σ_f A_f m(F_f G_fnᵀ)        (= ζ_n of the stress σ = δ at an interior node)

which depends on geometry only (:func:`fan_response`, cached per node and updated where
cracks change the mesh).  Then τ is in stress units and means what it says: under
uniform isotropic tension ``c`` every interior node has ``v⁺ = c`` exactly, on any mesh
and at any resolution; a node on a straight free boundary gets ``v⁺`` ≈ 0.8–0.9 c (0.8 c
on a regular grid) with ``n̂⁺`` close to the boundary (cracks meet free boundaries at
right angles).  Note that Eq. 3 also gives a compressed free edge ``v⁺ ≈ c/3`` with
``n̂⁺`` along its normal: with τ below ~0.4 × the compression such an edge splits parallel
to itself (the paper's formula; the presets keep τ well above it).  The optional
per-face ``face_scale`` multiplies ζ of each node by the area-weighted mean over its faces
(curvature weighting, §4.2.3), and the per-node
``residual`` (Eq. 14, in the same normalised units) is added last.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .geometry import _sym2_eig
from .relax import slot_index


@nb.njit(cache=True, fastmath=True, inline="always")
def _add_outer(acc, v, x, y, z, c):
    """acc[v] += c · f fᵀ for f = (x, y, z) (packed 6: xx, yy, zz, xy, yz, xz)."""
    acc[v, 0] += x * x * c
    acc[v, 1] += y * y * c
    acc[v, 2] += z * z * c
    acc[v, 3] += x * y * c
    acc[v, 4] += y * z * c
    acc[v, 5] += x * z * c


@nb.njit(cache=True, fastmath=True)
def _add_m(acc, v, x, y, z, sign):
    """acc[v] += sign · m(f) for f = (x, y, z): outer product over length (packed 6)."""
    n = np.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        return
    _add_outer(acc, v, x, y, z, sign / n)


@nb.njit(cache=True, fastmath=True)
def _corner_force(W, f, a, i, t11, t22, t12):
    """Force of stress t on corner i of face f (Eq. 1): −A F t G_iᵀ."""
    gi0 = W[f, 2 * i]
    gi1 = W[f, 2 * i + 1]
    w0 = t11 * gi0 + t12 * gi1
    w1 = t12 * gi0 + t22 * gi1
    return (-a * (W[f, 6] * w0 + W[f, 7] * w1),
            -a * (W[f, 8] * w0 + W[f, 9] * w1),
            -a * (W[f, 10] * w0 + W[f, 11] * w1))


@nb.njit(cache=True, fastmath=True)
def separation_tensors(faces, W, stress, n_vertices, kappa, face_scale, residual, zeta, lam,
                       threshold=-np.inf):
    """ζ (Eq. 3) normalised by κ_n, plus residual, and its largest eigenvalue per node.

    Parameters
    ----------
    faces : (M, 3) int64; W : (M, 13) packed G, F, area; stress : (M, 3) packed.
    n_vertices : int
    kappa : (≥N,) float64 — fan response κ_n (:func:`fan_response`), length units.
    face_scale : (M,) float64 or None — per-face multiplier of ζ; a node takes the
        area-weighted mean over its faces (§4.2.3).
    residual : (≥N, 6) float64 — Eq. 14 residual tensors (packed xx, yy, zz, xy, yz, xz).
    zeta : (≥N, 6) float64 — output, packed like ``residual``.
    lam : (≥N,) float64 — output, largest eigenvalue ``v⁺`` of ζ (stress units).
    threshold : float — only where a cheap upper bound of ``v⁺`` (Gershgorin's)
        exceeds it is the eigenvalue solved exactly; elsewhere ``lam`` holds that bound,
        which is ≤ threshold.  The loop passes τ: it only needs to know who fails.
    """
    N = n_vertices
    sp = np.zeros((N, 3))  # Σ f⁺
    sm = np.zeros((N, 3))  # Σ f⁻
    mm = np.zeros((N, 6))  # Σ m(f⁺) − Σ m(f⁻)
    if face_scale is not None:
        wsum = np.zeros(N)
        asum = np.zeros(N)
        for f in range(faces.shape[0]):
            for i in range(3):
                wsum[faces[f, i]] += W[f, 12] * face_scale[f]
                asum[faces[f, i]] += W[f, 12]
    for f in range(faces.shape[0]):
        l1, l2, c, s = _sym2_eig(stress[f, 0], stress[f, 1], stress[f, 2])
        a = W[f, 12]
        # σ⁺ and σ⁻ in the element frame (eigenvectors (c, s) and (−s, c)).
        p1 = max(l1, 0.0)
        p2 = max(l2, 0.0)
        n1 = min(l1, 0.0)
        n2 = min(l2, 0.0)
        if p1 > 0.0:
            t11 = p1 * c * c + p2 * s * s
            t22 = p1 * s * s + p2 * c * c
            t12 = (p1 - p2) * c * s
            for i in range(3):
                v = faces[f, i]
                x, y, z = _corner_force(W, f, a, i, t11, t22, t12)
                sp[v, 0] += x
                sp[v, 1] += y
                sp[v, 2] += z
                _add_m(mm, v, x, y, z, 1.0)
        if n2 < 0.0:
            t11 = n1 * c * c + n2 * s * s
            t22 = n1 * s * s + n2 * c * c
            t12 = (n1 - n2) * c * s
            for i in range(3):
                v = faces[f, i]
                x, y, z = _corner_force(W, f, a, i, t11, t22, t12)
                sm[v, 0] += x
                sm[v, 1] += y
                sm[v, 2] += z
                _add_m(mm, v, x, y, z, -1.0)
    for v in range(N):
        # ζ = ½(−m(Σf⁺) + Σm(f⁺) + m(Σf⁻) − Σm(f⁻))
        for k in range(6):
            zeta[v, k] = 0.0
        _add_m(zeta, v, sp[v, 0], sp[v, 1], sp[v, 2], -1.0)
        _add_m(zeta, v, sm[v, 0], sm[v, 1], sm[v, 2], 1.0)
        inv = 0.0 if kappa[v] <= 0.0 else 0.5 / kappa[v]
        if face_scale is not None and asum[v] > 0.0:
            inv *= wsum[v] / asum[v]
        for k in range(6):
            zeta[v, k] = (zeta[v, k] + mm[v, k]) * inv + residual[v, k]
        z = zeta[v]
        bound = max(z[0] + abs(z[3]) + abs(z[5]),
                    max(z[1] + abs(z[3]) + abs(z[4]), z[2] + abs(z[4]) + abs(z[5])))
        lam[v] = sym3_max_eigenvalue(z) if bound > threshold else bound


@nb.njit(cache=True, fastmath=True, inline="always")
def _zeta_and_eig(sp, sm, mm, kappa, scale, residual, zeta, lam, threshold, v):
    """Node v's normalised ζ from its sums (Eq. 3) and its largest eigenvalue (or the
    Gershgorin bound where that is ≤ ``threshold``)."""
    # ζ = ½(−m(Σf⁺) + Σm(f⁺) + m(Σf⁻) − Σm(f⁻))
    for k in range(6):
        zeta[v, k] = 0.0
    _add_m(zeta, v, sp[0], sp[1], sp[2], -1.0)
    _add_m(zeta, v, sm[0], sm[1], sm[2], 1.0)
    inv = 0.0 if kappa[v] <= 0.0 else 0.5 / kappa[v]
    inv *= scale
    for k in range(6):
        zeta[v, k] = (zeta[v, k] + mm[k]) * inv + residual[v, k]
    z = zeta[v]
    bound = max(z[0] + abs(z[3]) + abs(z[5]),
                max(z[1] + abs(z[3]) + abs(z[4]), z[2] + abs(z[4]) + abs(z[5])))
    lam[v] = sym3_max_eigenvalue(z) if bound > threshold else bound


@nb.njit(cache=True, fastmath=True, inline="always")
def split_stress(s11, s22, s12):
    """σ = σ⁺ + σ⁻ (packed, element frame) and which parts are nonzero (bit 1: σ⁺,
    bit 2: σ⁻).

    A definite stress is its own part (``det σ ≥ 0``: σ⁺ = σ if ``tr σ > 0``, σ⁻ = σ if
    ``tr σ < 0``), with no eigen-decomposition: under shrinkage nearly every element is.
    An indefinite one (eigenvalues ``l₁ > 0 > l₂``) is split by the half-angle form of
    its eigenvectors, ``e₁e₁ᵀ = ½(I + Q)``, ``Q = [[h, c], [c, −h]]/r`` (``h = ½(σ11 −
    σ22)``, ``c = σ12``, ``r = √(h² + c²)``): one square root and one division, where the
    normalised eigenvector costs two of each.  (Used by the chunked kernel; the one-chunk
    :func:`separation_tensors` keeps its eigenvectors, bit for bit as before.)"""
    tr = s11 + s22
    if s11 * s22 - s12 * s12 >= 0.0:
        if tr > 0.0:
            return s11, s22, s12, 0.0, 0.0, 0.0, 1
        if tr < 0.0:
            return 0.0, 0.0, 0.0, s11, s22, s12, 2
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0
    h = 0.5 * (s11 - s22)
    r = np.sqrt(h * h + s12 * s12)
    ir = 1.0 / r
    l1 = 0.5 * tr + r
    l2 = 0.5 * tr - r
    ch = h * ir
    sh = s12 * ir
    return (0.5 * l1 * (1.0 + ch), 0.5 * l1 * (1.0 - ch), 0.5 * l1 * sh,
            0.5 * l2 * (1.0 - ch), 0.5 * l2 * (1.0 + ch), -0.5 * l2 * sh, 3)


@nb.njit(cache=True, fastmath=True, inline="always")
def _corner_sums(faces, f, i, x, y, z, c, acc, mm, mixed, shared, start, srow, slot, q):
    """Corner i's force (x, y, z) into its slot columns ``q … q + 2`` at a shared node,
    else into ``acc`` and, times ``c = ±1/|f|``, its outer product into ``mm``."""
    k = slot_index(shared, start, srow, faces[f, i], f) if mixed else -1
    if k >= 0:
        slot[k, q] = x
        slot[k, q + 1] = y
        slot[k, q + 2] = z
        return
    v = faces[f, i]
    acc[v, 0] += x
    acc[v, 1] += y
    acc[v, 2] += z
    _add_outer(mm, v, x, y, z, c)


@nb.njit(cache=True, fastmath=True, inline="always")
def _scatter_part(faces, W, f, a, t11, t22, t12, acc, mm, sign, mixed, shared, start, srow,
                  slot, q):
    """Corner forces of face f's tensile (sign 1) or compressive (−1) part ``t`` (Eq. 1):
    into ``acc`` and ``mm`` (Eq. 3's sums, ``m(f) = f fᵀ/|f|``) at interior nodes, into
    slot columns ``q … q + 2`` at shared ones (``mixed`` runs).  The three ``1/|f|`` take
    one division (``1/|f₀| = |f₁||f₂| / (|f₀||f₁||f₂|)``; per corner where the product
    leaves the safe range)."""
    x0, y0, z0 = _corner_force(W, f, a, 0, t11, t22, t12)
    x1, y1, z1 = _corner_force(W, f, a, 1, t11, t22, t12)
    x2, y2, z2 = _corner_force(W, f, a, 2, t11, t22, t12)
    n0 = np.sqrt(x0 * x0 + y0 * y0 + z0 * z0)
    n1 = np.sqrt(x1 * x1 + y1 * y1 + z1 * z1)
    n2 = np.sqrt(x2 * x2 + y2 * y2 + z2 * z2)
    p = n0 * n1 * n2
    if 1e-290 < p < 1e290:
        ip = sign / p
        c0 = n1 * n2 * ip
        c1 = n0 * n2 * ip
        c2 = n0 * n1 * ip
    else:
        c0 = sign / n0 if n0 > 0.0 else 0.0
        c1 = sign / n1 if n1 > 0.0 else 0.0
        c2 = sign / n2 if n2 > 0.0 else 0.0
    _corner_sums(faces, f, 0, x0, y0, z0, c0, acc, mm, mixed, shared, start, srow, slot, q)
    _corner_sums(faces, f, 1, x1, y1, z1, c1, acc, mm, mixed, shared, start, srow, slot, q)
    _corner_sums(faces, f, 2, x2, y2, z2, c2, acc, mm, mixed, shared, start, srow, slot, q)


@nb.njit(cache=True, fastmath=True, parallel=True)
def _separation_chunked(faces, W, stress, N, kappa, face_scale, use_scale, residual, zeta,
                        lam, threshold, cptr, clo, chi, cmix, n_chunks, shared, start,
                        count, srow, slot):
    """:func:`separation_tensors` on fixed face chunks (:mod:`sim.chunks`): the chunks
    scatter their interior nodes' sums in face order, a shared node's corners write
    ``(f⁺, f⁻)`` into their slots and the node adds them in face order."""
    sp = np.zeros((N, 3))  # Σ f⁺
    sm = np.zeros((N, 3))  # Σ f⁻
    mm = np.zeros((N, 6))  # Σ m(f⁺) − Σ m(f⁻)
    scale = np.ones(N)
    if use_scale:
        wsum = np.zeros(N)
        asum = np.zeros(N)
        for c in nb.prange(n_chunks):
            for r in range(cptr[c], cptr[c + 1]):
                mixed = cmix[r]
                for f in range(clo[r], chi[r]):
                    for i in range(3):
                        k = slot_index(shared, start, srow, faces[f, i], f) if mixed else -1
                        if k >= 0:
                            slot[k, 0] = W[f, 12] * face_scale[f]
                            slot[k, 1] = W[f, 12]
                        else:
                            wsum[faces[f, i]] += W[f, 12] * face_scale[f]
                            asum[faces[f, i]] += W[f, 12]
        for v in nb.prange(N):
            for k in range(start[v], start[v] + count[v]):
                wsum[v] += slot[k, 0]
                asum[v] += slot[k, 1]
            if asum[v] > 0.0:
                scale[v] = wsum[v] / asum[v]
    for c in nb.prange(n_chunks):
        for r in range(cptr[c], cptr[c + 1]):
            mixed = cmix[r]  # the run's faces have a corner at a shared node
            for f in range(clo[r], chi[r]):
                p11, p22, p12, n11, n22, n12, parts = split_stress(
                    stress[f, 0], stress[f, 1], stress[f, 2])
                a = W[f, 12]
                if mixed:
                    for i in range(3):
                        k = slot_index(shared, start, srow, faces[f, i], f)
                        if k >= 0:
                            for q in range(6):
                                slot[k, q] = 0.0
                if parts & 1:
                    _scatter_part(faces, W, f, a, p11, p22, p12, sp, mm, 1.0, mixed, shared,
                                  start, srow, slot, 0)
                if parts & 2:
                    _scatter_part(faces, W, f, a, n11, n22, n12, sm, mm, -1.0, mixed, shared,
                                  start, srow, slot, 3)
    for v in nb.prange(N):
        for k in range(start[v], start[v] + count[v]):
            sp[v, 0] += slot[k, 0]
            sp[v, 1] += slot[k, 1]
            sp[v, 2] += slot[k, 2]
            _add_m(mm, v, slot[k, 0], slot[k, 1], slot[k, 2], 1.0)
            sm[v, 0] += slot[k, 3]
            sm[v, 1] += slot[k, 4]
            sm[v, 2] += slot[k, 5]
            _add_m(mm, v, slot[k, 3], slot[k, 4], slot[k, 5], -1.0)
        _zeta_and_eig(sp[v], sm[v], mm[v], kappa, scale[v], residual, zeta, lam, threshold, v)


def separation(faces, W, stress, n_vertices, kappa, face_scale, residual, zeta, lam,
               threshold=-np.inf, chunks=None):
    """:func:`separation_tensors`, on every numba thread where ``chunks``
    (:class:`sim.chunks.Chunks`) has several chunks (the same results for any thread
    count; rounding may differ from the one-chunk scatter, see :mod:`sim.chunks`)."""
    if chunks is None or chunks.n_chunks == 1:
        separation_tensors(faces, W, stress, n_vertices, kappa, face_scale, residual, zeta,
                           lam, threshold)
        return
    _separation_chunked(faces, W, stress, int(n_vertices), kappa,
                        _NO_SCALE if face_scale is None else face_scale,
                        face_scale is not None, residual, zeta, lam, float(threshold),
                        *chunks.arrays,
                        np.empty((max(chunks.n_pool, 1), 6)))


_NO_SCALE = np.ones(1)


@nb.njit(cache=True)
def fan_response(faces, W, verts, ptr, inc, kappa):
    """κ_n = λ_max(T_n), T_n = ½ Σ_f A_f m(F_f G_fnᵀ), for the vertices ``verts``.

    Parameters
    ----------
    faces : (M, 3) int64; W : (M, 13) packed element data.
    verts : (K,) int64 — vertices to update.
    ptr, inc : CSR lists of incident faces: the faces of ``verts[k]`` are
        ``inc[ptr[k]:ptr[k + 1]]``.
    kappa : (≥N,) float64 — written at ``verts`` (length units).
    """
    t = np.zeros(6)
    z = np.zeros((1, 6))
    for k in range(verts.shape[0]):
        v = verts[k]
        for c in range(6):
            z[0, c] = 0.0
        for j in range(ptr[k], ptr[k + 1]):
            f = inc[j]
            i = 0
            while faces[f, i] != v:
                i += 1
            g0 = W[f, 2 * i]
            g1 = W[f, 2 * i + 1]
            x = W[f, 6] * g0 + W[f, 7] * g1
            y = W[f, 8] * g0 + W[f, 9] * g1
            q = W[f, 10] * g0 + W[f, 11] * g1
            _add_m(z, 0, x, y, q, 0.5 * W[f, 12])
        for c in range(6):
            t[c] = z[0, c]
        kappa[v] = sym3_max_eigenvalue(t)


def incident_csr(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR (ptr, inc) of the faces incident to every vertex ``0 … n_vertices − 1``."""
    flat = faces.ravel()
    ptr = np.zeros(n_vertices + 1, np.int64)
    ptr[1:] = np.cumsum(np.bincount(flat, minlength=n_vertices))
    return ptr, (np.argsort(flat, kind="stable") // 3).astype(np.int64)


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
    lam = q + 2.0 * p * np.cos(phi)
    if r < REFINE_R:
        lam = _rayleigh_refine(z, lam)
    return lam


# Near a repeated largest eigenvalue (r → −1) arccos loses half the digits (~1e-8
# relative); below this r the estimate is refined by the Rayleigh quotient of its
# eigenvector, which is accurate to rounding (quadratic in the vector's error).
REFINE_R = -0.9


@nb.njit(cache=True)
def _rayleigh_refine(z, lam):
    """Rayleigh quotient vᵀ Z v of the eigenvector estimate for ``lam`` (no allocation)."""
    a, b, c, d, e, f = z[0] - lam, z[1] - lam, z[2] - lam, z[3], z[4], z[5]
    # rows of Z − λI: (a d f), (d b e), (f e c); the eigenvector is their largest cross product
    x0, y0, w0 = d * e - f * b, f * d - a * e, a * b - d * d  # r0 × r1
    x1, y1, w1 = d * c - f * e, f * f - a * c, a * e - d * f  # r0 × r2
    x2, y2, w2 = b * c - e * e, e * f - d * c, d * e - b * f  # r1 × r2
    n0 = x0 * x0 + y0 * y0 + w0 * w0
    n1 = x1 * x1 + y1 * y1 + w1 * w1
    n2 = x2 * x2 + y2 * y2 + w2 * w2
    if n0 >= n1 and n0 >= n2:
        x, y, w, n = x0, y0, w0, n0
    elif n1 >= n2:
        x, y, w, n = x1, y1, w1, n1
    else:
        x, y, w, n = x2, y2, w2, n2
    if n == 0.0 or not n > 1e-24 * (a * a + b * b + c * c + d * d + e * e + f * f) ** 2:
        # (numerically) repeated: any vector orthogonal to the dominant row is in the
        # top eigenspace
        ra = a * a + d * d + f * f
        rb = d * d + b * b + e * e
        rc = f * f + e * e + c * c
        if ra >= rb and ra >= rc:
            u0, u1, u2 = a, d, f
        elif rb >= rc:
            u0, u1, u2 = d, b, e
        else:
            u0, u1, u2 = f, e, c
        if u0 == 0.0 and u1 == 0.0 and u2 == 0.0:
            return lam
        if abs(u0) <= abs(u1) and abs(u0) <= abs(u2):  # cross with the least-aligned axis
            x, y, w = 0.0, -u2, u1
        elif abs(u1) <= abs(u2):
            x, y, w = u2, 0.0, -u0
        else:
            x, y, w = -u1, u0, 0.0
        n = x * x + y * y + w * w
    zx = z[0] * x + z[3] * y + z[5] * w
    zy = z[3] * x + z[1] * y + z[4] * w
    zw = z[5] * x + z[4] * y + z[2] * w
    return (x * zx + y * zy + w * zw) / n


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
