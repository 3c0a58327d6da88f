"""The separation tensor ζ (Eq. 3, §3.4) normalised by the node length scale ℓ_n, and the
closed-form symmetric 3×3 eigen-solvers used to find v⁺ and n̂⁺."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from sim import CrackMesh, primitives
from sim import separation
from sim.separation import pack_outer, sym3_eigenvector, sym3_max_eigenvalue, unpack_sym3

seeds = st.integers(0, 2**32 - 1)
ISO = np.diag([1.0, 1.0, 0.0])


# ----------------------------------------------------------------------------- helpers

def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _to_face_frames(mesh: CrackMesh, S: np.ndarray) -> np.ndarray:
    """World-space in-plane tensor S (3×3) → packed stress Eᵀ S E in each face frame."""
    L = np.einsum("fri,rs,fsj->fij", mesh.frames, S, mesh.frames)
    return np.column_stack([L[:, 0, 0], L[:, 1, 1], L[:, 0, 1]])


def _unpack2(s: np.ndarray) -> np.ndarray:
    out = np.empty(s.shape[:-1] + (2, 2))
    out[..., 0, 0], out[..., 1, 1] = s[..., 0], s[..., 1]
    out[..., 0, 1] = out[..., 1, 0] = s[..., 2]
    return out


def _sep(mesh: CrackMesh, stress=None, scale=None, residual=None):
    """Run the kernel → (ζ packed (N, 6), v⁺ (N,))."""
    N = mesh.n_vertices
    zeta, lam = np.zeros((N, 6)), np.zeros(N)
    separation.separation_tensors(mesh.faces, mesh.W, mesh.stress if stress is None else stress,
                                  N, scale, np.zeros((N, 6)) if residual is None else residual,
                                  zeta, lam)
    return zeta, lam


def _m(v: np.ndarray) -> np.ndarray:
    """m(v) = v vᵀ / |v| (0 for v = 0), batched over leading axes."""
    n = np.linalg.norm(v, axis=-1)
    inv = np.divide(1.0, n, out=np.zeros_like(n), where=n > 0)
    return np.einsum("...i,...j->...ij", v, v) * inv[..., None, None]


def _reference_zeta(mesh: CrackMesh, stress: np.ndarray) -> np.ndarray:
    """Independent numpy Eq. 3: split σ = σ⁺ + σ⁻ by eigenvalue sign, forces from Eq. 1
    (f_i = −A F σ± G_iᵀ), ζ = ½(−m(Σf⁺) + Σm(f⁺) + m(Σf⁻) − Σm(f⁻)), divided by
    ℓ_n = Σ_f A_f |G_fn|.  Returns (N, 3, 3)."""
    N, faces = mesh.n_vertices, mesh.faces
    A, F, G = mesh.area, mesh.F, mesh.G
    w, V = np.linalg.eigh(_unpack2(stress))
    sp = np.einsum("fik,fk,fjk->fij", V, np.maximum(w, 0.0), V)
    sm = np.einsum("fik,fk,fjk->fij", V, np.minimum(w, 0.0), V)
    fp = -A[:, None, None] * np.einsum("frk,fkl,fnl->fnr", F, sp, G)
    fm = -A[:, None, None] * np.einsum("frk,fkl,fnl->fnr", F, sm, G)
    Sp, Sm = np.zeros((N, 3)), np.zeros((N, 3))
    Mp, Mm = np.zeros((N, 3, 3)), np.zeros((N, 3, 3))
    np.add.at(Sp, faces, fp)
    np.add.at(Sm, faces, fm)
    np.add.at(Mp, faces, _m(fp))
    np.add.at(Mm, faces, _m(fm))
    ell = np.zeros(N)
    np.add.at(ell, faces, A[:, None] * np.linalg.norm(G, axis=2))
    zeta = 0.5 * (-_m(Sp) + Mp + _m(Sm) - Mm)
    return zeta / ell[:, None, None]


def _plane_masks(pos: np.ndarray):
    """(boundary, corner) vertex masks of primitives.plane (boundary is not jittered)."""
    on = np.abs(pos[:, :2]) > 0.5 - 1e-12
    return on.any(axis=1), on.all(axis=1)


def _tri_lattice(n: int):
    """Equilateral triangle lattice, n × n points, unit edges; straight rows at y = 0."""
    h = np.sqrt(3) / 2
    idx = {}
    pts = []
    for j in range(n):
        for i in range(n):
            idx[i, j] = len(pts)
            pts.append((i + 0.5 * (j % 2), j * h, 0.0))
    faces = []
    for j in range(n - 1):
        for i in range(n - 1):
            if j % 2 == 0:
                faces += [(idx[i, j], idx[i + 1, j], idx[i, j + 1]),
                          (idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1])]
            else:
                faces += [(idx[i, j], idx[i + 1, j + 1], idx[i, j + 1]),
                          (idx[i, j], idx[i + 1, j], idx[i + 1, j + 1])]
    return np.array(pts), np.array(faces, np.int64)


def _eigvecs(zeta: np.ndarray, lam: np.ndarray) -> np.ndarray:
    return np.array([sym3_eigenvector(zeta[v], lam[v]) for v in range(len(lam))])


# ------------------------------------------------------------------------- Eq. 3

@settings(max_examples=20, deadline=None)
@given(seeds, st.sampled_from(["plane", "sphere"]))
def test_matches_reference_eq3(seed, kind):
    """§3.4 Eq. 3 against an independent numpy implementation, for random mixed-sign
    stresses (tensile and compressive parts both present) on a jittered plane and an
    icosphere; v⁺ is the largest eigenvalue of ζ.  The optional per-node scale multiplies
    the normalised ζ and the residual (Eq. 14) is added afterwards."""
    rng = np.random.default_rng(seed)
    pos, faces = primitives.plane(6, rng=seed % 997) if kind == "plane" else primitives.icosphere(1)
    mesh = CrackMesh(pos, faces)
    mesh.stress[:] = rng.standard_normal(mesh.stress.shape) + rng.uniform(-1, 1)
    zeta, lam = _sep(mesh)
    ref = _reference_zeta(mesh, mesh.stress)
    tol = 1e-11 * np.abs(ref).max()
    assert_allclose(unpack_sym3(zeta), ref, atol=tol)
    assert_allclose(lam, np.linalg.eigvalsh(ref)[:, -1], atol=tol)
    N = mesh.n_vertices
    scale = rng.uniform(0.5, 2.0, N)
    residual = rng.standard_normal((N, 6))
    zeta2, lam2 = _sep(mesh, scale=scale, residual=residual)
    ref2 = ref * scale[:, None, None] + unpack_sym3(residual)
    assert_allclose(unpack_sym3(zeta2), ref2, atol=tol * 10)
    assert_allclose(lam2, np.linalg.eigvalsh(ref2)[:, -1], atol=tol * 10)


def test_equilateral_lattice_isotropic_tension_c_over_4():
    """§3.4 with the ℓ_n normalisation (module notes): under isotropic tension c·I a node
    of a regular (equilateral) mesh has v⁺ = c/4, in the interior (ζ = c/4 in-plane
    isotropic) and on a straight free boundary, where ζ = diag(c/4 tangent, −c/12 normal,
    0): n̂⁺ is tangent to the boundary, i.e. the crack runs perpendicular to it (§4.1)."""
    pos, faces = _tri_lattice(10)
    mesh = CrackMesh(pos, faces)
    c = 3.0
    mesh.stress[:] = _to_face_frames(mesh, c * ISO)
    zeta, lam = _sep(mesh)
    valence = np.array([len(mesh.vf[v]) for v in range(mesh.n_vertices)])
    interior = valence == 6
    assert interior.sum() >= 40
    assert_allclose(lam[interior], c / 4, rtol=1e-12)
    assert_allclose(unpack_sym3(zeta[interior]),
                    np.broadcast_to(c / 4 * ISO, (interior.sum(), 3, 3)), atol=1e-12 * c)
    bottom = (np.abs(pos[:, 1]) < 1e-12) & (pos[:, 0] > 0.5) & (pos[:, 0] < 8.5)
    assert bottom.sum() == 8
    assert_allclose(lam[bottom], c / 4, rtol=1e-12)
    assert_allclose(unpack_sym3(zeta[bottom]),
                    np.broadcast_to(np.diag([c / 4, -c / 12, 0.0]), (8, 3, 3)), atol=1e-12 * c)
    v = _eigvecs(zeta, lam)[bottom]
    assert_allclose(np.abs(v[:, 0]), 1.0, atol=1e-9)


def test_regular_right_triangle_grid_isotropic_tension():
    """§3.4 on primitives.plane(jitter=0) (every quad split along the same diagonal):
    each interior node sees opposite edges with normals ±x̂, ±ŷ (length h) and ±(x̂−ŷ)/√2
    (length h√2), so ζ/ℓ = (c/2)(x̂x̂ + ŷŷ + (√2/2)(x̂−ŷ)(x̂−ŷ)ᵀ)/(2+√2) and
    v⁺ = √2·c/4 ≈ 0.354c (not c/4: the node's stencil is anisotropic), with n̂⁺ ⟂ the
    diagonals; straight-boundary nodes give ≈ 0.283c.  Pins the exact Eq. 3 value."""
    pos, faces = primitives.plane(8, jitter=0.0)
    mesh = CrackMesh(pos, faces)
    c = 1.0
    mesh.stress[:] = [c, c, 0.0]
    zeta, lam = _sep(mesh)
    bnd, corner = _plane_masks(pos)
    assert_allclose(lam[~bnd], np.sqrt(2) * c / 4, rtol=1e-12)
    d = np.array([1.0, -1.0, 0.0]) / np.sqrt(2)
    M = (np.diag([1.0, 1.0, 0.0]) + np.sqrt(2) / 2 * np.outer([1, -1, 0], [1, -1, 0])) / (2 + np.sqrt(2))
    assert_allclose(unpack_sym3(zeta[~bnd]), np.broadcast_to(c / 2 * M, ((~bnd).sum(), 3, 3)),
                    atol=1e-12)
    v = _eigvecs(zeta, lam)[~bnd]
    assert_allclose(np.abs(v @ d), 1.0, atol=1e-9)
    side = bnd & ~corner
    assert np.all((lam[side] > 0.27 * c) & (lam[side] < 0.30 * c))


@pytest.mark.parametrize("cells", [20, 40])
def test_isotropic_tension_jittered_plane(cells):
    """§3.4 under isotropic tension c·I on a jittered plane.  At interior nodes Σf = 0, so
    ζ/ℓ = (c/2) Σ A|∇φ| n̂n̂ᵀ / ℓ exactly: zero out-of-plane row, trace c/2, hence
    c/4 ≤ v⁺ ≤ c/2; the median is within 25 % of c/4.  Free straight-boundary nodes (not
    corners) also have median v⁺ within 25 % of c/4 and n̂⁺ tangent to the boundary
    (median angle < 10°, all < 30°): cracks meet a free boundary at right angles."""
    pos, faces = primitives.plane(cells, rng=cells)
    mesh = CrackMesh(pos, faces)
    c = 2.0
    mesh.stress[:] = _to_face_frames(mesh, c * ISO)
    zeta, lam = _sep(mesh)
    Z = unpack_sym3(zeta)
    bnd, corner = _plane_masks(pos)
    zi = Z[~bnd]
    assert_allclose(zi[:, 2, :], 0.0, atol=1e-12 * c)
    assert_allclose(np.trace(zi, axis1=1, axis2=2), c / 2, rtol=1e-12)
    assert np.all(lam[~bnd] >= c / 4 * (1 - 1e-12)) and np.all(lam[~bnd] <= c / 2)
    assert abs(np.median(lam[~bnd]) / (c / 4) - 1) < 0.25
    side = bnd & ~corner
    assert abs(np.median(lam[side]) / (c / 4) - 1) < 0.25
    v = _eigvecs(zeta, lam)
    on_x = np.abs(pos[:, 0]) > 0.5 - 1e-12  # tangent ŷ on x = ±½, x̂ on y = ±½
    tangent_comp = np.where(on_x, np.abs(v[:, 1]), np.abs(v[:, 0]))[side]
    angle = np.degrees(np.arccos(np.clip(tangent_comp, 0, 1)))
    assert np.median(angle) < 10.0
    assert angle.max() < 30.0


@settings(max_examples=10, deadline=None)
@given(st.floats(0.0, np.pi), st.floats(0.1, 10.0))
def test_uniaxial_tension(theta, c):
    """§3.4 / §4.2.1 uniaxial tension σ = c e⊗e (e in-plane, converted to each face frame
    as Eᵀ(c e eᵀ)E): every interior force is parallel to e and Σf = 0, so ζ/ℓ =
    (c/2)·Σ A|e·∇φ|/ℓ · e eᵀ exactly: n̂⁺ = ±e at every interior node (cracks open
    against the pull) and v⁺ has that value; its median is ≈ c/π (mean |cos| = 2/π)."""
    pos, faces = primitives.plane(16, rng=5)
    mesh = CrackMesh(pos, faces)
    e = np.array([np.cos(theta), np.sin(theta), 0.0])
    mesh.stress[:] = _to_face_frames(mesh, c * np.outer(e, e))
    zeta, lam = _sep(mesh)
    bnd, _ = _plane_masks(pos)
    N = mesh.n_vertices
    grad = np.einsum("frk,fnk->fnr", mesh.frames, mesh.G)  # world ∇φ_n per face
    num, ell = np.zeros(N), np.zeros(N)
    np.add.at(num, mesh.faces, mesh.area[:, None] * np.abs(grad @ e))
    np.add.at(ell, mesh.faces, mesh.area[:, None] * np.linalg.norm(grad, axis=2))
    expected = 0.5 * c * num / ell
    assert_allclose(lam[~bnd], expected[~bnd], rtol=1e-11)
    assert_allclose(unpack_sym3(zeta[~bnd]), expected[~bnd, None, None] * np.outer(e, e),
                    atol=1e-11 * c)
    v = _eigvecs(zeta, lam)[~bnd]
    assert_allclose(np.abs(v @ e), 1.0, atol=1e-9)
    assert abs(np.median(lam[~bnd]) / (c / np.pi) - 1) < 0.1


def test_pure_compression_does_not_fail_interior():
    """§3.4: pure compression σ = −c·I produces no tensile separation at interior nodes:
    Σf⁻ = 0 there, so ζ = −½ Σ m(f⁻) ≤ 0 and v⁺ ≤ 0 (it is 0, the out-of-plane direction)."""
    pos, faces = primitives.plane(20, rng=9)
    mesh = CrackMesh(pos, faces)
    c = 5.0
    mesh.stress[:] = _to_face_frames(mesh, -c * ISO)
    zeta, lam = _sep(mesh)
    bnd, _ = _plane_masks(pos)
    assert np.all(lam[~bnd] <= 1e-12 * c)
    ev = np.linalg.eigvalsh(unpack_sym3(zeta[~bnd]))
    assert np.all(ev[:, :2] < -0.05 * c)  # both in-plane eigenvalues clearly compressive


@settings(max_examples=15, deadline=None)
@given(seeds)
def test_sign_flip_antisymmetry(seed):
    """Eq. 3 is built so that tension and compression enter with opposite signs: for a
    stress field that is tensile (σ ⪰ 0) in every element, ζ(−σ) = −ζ(σ) at every node."""
    rng = np.random.default_rng(seed)
    pos, faces = primitives.plane(6, rng=seed % 997)
    mesh = CrackMesh(pos, faces)
    a = rng.standard_normal((mesh.n_faces, 2, 2))
    S = np.einsum("fij,fkj->fik", a, a)  # PSD
    s = np.column_stack([S[:, 0, 0], S[:, 1, 1], S[:, 0, 1]])
    zp, _ = _sep(mesh, s)
    zm, _ = _sep(mesh, -s)
    assert_allclose(zm, -zp, atol=1e-12 * np.abs(zp).max())


@settings(max_examples=15, deadline=None)
@given(seeds)
def test_rigid_rotation_invariance(seed):
    """§3.4: ζ is assembled from world forces (Eq. 1), so rotating the mesh by R with the
    per-frame stress unchanged gives ζ' = R ζ Rᵀ: same v⁺, eigenvectors rotated (|n̂'·Rn̂|
    = 1 where the top eigenvalue is well separated)."""
    rng = np.random.default_rng(seed)
    R = _rotation(rng)
    pos, faces = primitives.plane(8, rng=seed % 997)
    a = CrackMesh(pos, faces)
    b = CrackMesh(pos @ R.T + rng.uniform(-3, 3, 3), faces)
    s = rng.standard_normal(a.stress.shape) + 0.5
    za, la = _sep(a, s)
    zb, lb = _sep(b, s)
    tol = 1e-11 * np.abs(za).max()
    assert_allclose(unpack_sym3(zb), R @ unpack_sym3(za) @ R.T, atol=tol)
    assert_allclose(lb, la, atol=tol)
    ev = np.linalg.eigvalsh(unpack_sym3(za))
    ok = (ev[:, 2] - ev[:, 1]) > 1e-3 * np.abs(ev).max()
    assert ok.sum() > 0.5 * len(ok)
    va, vb = _eigvecs(za, la)[ok], _eigvecs(zb, lb)[ok]
    assert_allclose(np.abs(np.einsum("ni,ni->n", vb, va @ R.T)), 1.0, atol=1e-6)


def test_resolution_and_scale_independence():
    """§3.4 with ℓ_n normalisation (module notes): v⁺ is in stress units, so the same
    uniform tension gives about the same v⁺ on plane(20) and plane(60) (medians within
    10 %, interior and free boundary, also for uniaxial tension), and exactly the same ζ
    when the mesh is scaled by 1000 (toughness τ does not depend on mesh size)."""
    e = np.array([0.6, 0.8, 0.0])
    med = {}
    for cells in (20, 60):
        pos, faces = primitives.plane(cells, rng=1)
        mesh = CrackMesh(pos, faces)
        bnd, corner = _plane_masks(pos)
        _, lam = _sep(mesh, _to_face_frames(mesh, ISO))
        _, lam_u = _sep(mesh, _to_face_frames(mesh, np.outer(e, e)))
        med[cells] = (np.median(lam[~bnd]), np.median(lam[bnd & ~corner]),
                      np.median(lam_u[~bnd]))
    assert_allclose(med[20], med[60], rtol=0.1)
    pos, faces = primitives.plane(10, rng=2)
    s = np.random.default_rng(0).standard_normal((len(faces), 3))
    z1, _ = _sep(CrackMesh(pos, faces), s)
    z2, _ = _sep(CrackMesh(pos * 1000.0, faces), s)
    assert_allclose(z2, z1, atol=1e-11 * np.abs(z1).max())


# ------------------------------------------------------------ 3×3 eigen-solvers

unit = st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False).map(
    lambda x: 0.0 if abs(x) < 1e-12 else x)


def _check_top_eigenpair(z6: np.ndarray):
    A = unpack_sym3(z6)
    nrm = max(np.abs(A).max(), 1e-300)
    w = np.linalg.eigvalsh(A)
    lam = sym3_max_eigenvalue(z6)
    assert abs(lam - w[-1]) <= 1e-12 * nrm + 1e-300
    v = sym3_eigenvector(z6, lam)
    assert_allclose(np.linalg.norm(v), 1.0, atol=1e-12)
    assert np.linalg.norm(A @ v - w[-1] * v) <= 1e-8 * nrm
    return lam, v, w


@settings(max_examples=50, deadline=None)
@given(st.lists(unit, min_size=6, max_size=6), st.sampled_from([1e-6, 1.0, 1e6]))
def test_sym3_random_matches_eigh(vals, scale):
    """§3.4 eigendecomposition of ζ: the closed-form largest eigenvalue equals
    numpy.linalg.eigh's, the eigenvector is a unit vector with residual ‖ζv − v⁺v‖ ≈ 0,
    and it is ± eigh's eigenvector when the top eigenvalue is well separated."""
    z6 = scale * np.array(vals)
    lam, v, w = _check_top_eigenpair(z6)
    nrm = np.abs(z6).max()
    if nrm > 0 and w[-1] - w[-2] > 1e-3 * nrm:
        u = np.linalg.eigh(unpack_sym3(z6))[1][:, -1]
        assert_allclose(abs(v @ u), 1.0, atol=1e-8)


@settings(max_examples=50, deadline=None)
@given(seeds, st.floats(-5, 5), st.floats(-5, 5))
def test_sym3_repeated_eigenvalues(seed, lam_rep, lam_single):
    """§3.4 degenerate ζ: for Q diag(a, a, b) Qᵀ the largest eigenvalue is max(a, b); when
    the repeated a is the largest, any unit vector of its 2-D eigenspace is acceptable
    (checked: orthogonal to the b-eigenvector)."""
    rng = np.random.default_rng(seed)
    Q = _rotation(rng)
    A = Q @ np.diag([lam_rep, lam_rep, lam_single]) @ Q.T
    z6 = np.array([A[0, 0], A[1, 1], A[2, 2], A[0, 1], A[1, 2], A[0, 2]])
    lam, v, w = _check_top_eigenpair(z6)
    nrm = max(abs(lam_rep), abs(lam_single), 1e-300)
    assert abs(lam - max(lam_rep, lam_single)) <= 1e-12 * nrm + 1e-14
    gap = lam_rep - lam_single
    if gap > 1e-6 * nrm:
        assert abs(v @ Q[:, 2]) < 1e-6
    elif -gap > 1e-6 * nrm:
        assert_allclose(abs(v @ Q[:, 2]), 1.0, atol=1e-9)


@pytest.mark.parametrize("diag", [(1.0, 1.0, 0.0), (0.0, 1.0, 1.0), (1.0, 0.0, 1.0),
                                  (2.0, 2.0, 2.0), (0.0, 0.0, 0.0), (-1.0, -1.0, -3.0)])
def test_sym3_diagonal_degenerate(diag):
    """§3.4: diagonal ζ with repeated largest eigenvalue (e.g. diag(1,1,0), the in-plane
    isotropic tensor of a flat node) gives v⁺ = max and a unit eigenvector inside that
    eigenspace."""
    z6 = np.array([*diag, 0.0, 0.0, 0.0])
    lam = sym3_max_eigenvalue(z6)
    assert lam == max(diag)
    v = sym3_eigenvector(z6, lam)
    assert_allclose(np.linalg.norm(v), 1.0, atol=1e-15)
    off = np.array(diag) != max(diag)
    assert_allclose(v[off], 0.0, atol=1e-15)


def test_unpack_and_pack_order():
    """Packed order (xx, yy, zz, xy, yz, xz) of ζ and of the Eq. 14 residual m(n̂)."""
    z = np.arange(1.0, 7.0)
    assert_allclose(unpack_sym3(z), [[1, 4, 6], [4, 2, 5], [6, 5, 3]])
    n = np.array([2.0, 3.0, 6.0]) / 7.0
    assert_allclose(unpack_sym3(pack_outer(n, 2.5)), 2.5 * np.outer(n, n), atol=1e-15)
