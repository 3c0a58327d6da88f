"""The separation tensor ζ (Eq. 3, §3.4), normalised by each node's fan response κ_n
(sim.separation module notes), and the closed-form symmetric 3×3 eigen-solvers that give
v⁺ and n̂⁺."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from sim import CrackMesh, primitives
from sim import separation
from sim.separation import pack_outer, sym3_eigenvector, sym3_max_eigenvalue, unpack_sym3

seeds = st.integers(0, 2**32 - 1)
ISO = np.diag([1.0, 1.0, 0.0])
# sym3_max_eigenvalue loses accuracy (≈ 1e-8 relative) when the largest eigenvalue is
# repeated, see test_sym3_repeated_top_eigenvalue_full_precision; tests comparing
# against an independent eigensolver allow for that where such nodes can occur.
REPEATED_RTOL = 1e-7


# ----------------------------------------------------------------------------- helpers

from physics_helpers import rotation as _rotation  # noqa: E402
from physics_helpers import to_face_frames as _to_face_frames  # noqa: E402
from physics_helpers import unpack2 as _unpack2  # noqa: E402


def _pack3(A: np.ndarray) -> np.ndarray:
    return np.stack([A[..., 0, 0], A[..., 1, 1], A[..., 2, 2], A[..., 0, 1], A[..., 1, 2],
                     A[..., 0, 2]], axis=-1)


def _sep(mesh: CrackMesh, stress=None, face_scale=None, residual=None, threshold=-np.inf):
    """Run the kernel with the mesh's κ → (ζ packed (N, 6), v⁺ (N,))."""
    N = mesh.n_vertices
    zeta, lam = np.zeros((N, 6)), np.zeros(N)
    separation.separation_tensors(mesh.faces, mesh.W, mesh.stress if stress is None else stress,
                                  N, mesh.kappa, face_scale,
                                  np.zeros((N, 6)) if residual is None else residual,
                                  zeta, lam, threshold)
    return zeta, lam


def _m(v: np.ndarray) -> np.ndarray:
    """m(v) = v vᵀ / |v| (0 for v = 0), batched over leading axes."""
    n = np.linalg.norm(v, axis=-1)
    inv = np.divide(1.0, n, out=np.zeros_like(n), where=n > 0)
    return np.einsum("...i,...j->...ij", v, v) * inv[..., None, None]


def _reference_T(mesh: CrackMesh) -> np.ndarray:
    """T_n = ½ Σ_f A_f m(F_f G_fnᵀ) (N, 3, 3): ζ of unit isotropic tension at an interior node."""
    grad = np.einsum("frk,fnk->fnr", mesh.F, mesh.G)
    T = np.zeros((mesh.n_vertices, 3, 3))
    np.add.at(T, mesh.faces, 0.5 * mesh.area[:, None, None, None] * _m(grad))
    return T


def _reference_zeta(mesh: CrackMesh, stress: np.ndarray) -> np.ndarray:
    """Independent numpy Eq. 3: split σ = σ⁺ + σ⁻ by eigenvalue sign, forces from Eq. 1
    (f_i = −A F σ± G_iᵀ), ζ = ½(−m(Σf⁺) + Σm(f⁺) + m(Σf⁻) − Σm(f⁻)), divided by
    κ_n = λ_max(T_n) (numpy eigvalsh).  Returns (N, 3, 3)."""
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
    kappa = np.linalg.eigvalsh(_reference_T(mesh))[:, -1]
    zeta = 0.5 * (-_m(Sp) + Mp + _m(Sm) - Mm)
    return zeta / kappa[:, None, None]


def _plane_masks(pos: np.ndarray):
    """(boundary, corner) vertex masks of primitives.plane (its boundary is not jittered)."""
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


# ------------------------------------------------------------------ Eq. 3 and κ

@settings(max_examples=20, deadline=None)
@given(seeds, st.sampled_from(["plane", "sphere"]))
def test_matches_reference_eq3(seed, kind):
    """§3.4 Eq. 3 against an independent numpy implementation (σ± split, Eq. 1 forces,
    m(v) = vvᵀ/|v|, ζ/κ_n), for random mixed-sign stresses on a jittered plane and an
    icosphere; v⁺ is ζ's largest eigenvalue.  A per-face scale (§4.2.3) multiplies each
    node's normalised ζ by its area-weighted mean over the node's faces, and the residual
    (Eq. 14) is added after it."""
    rng = np.random.default_rng(seed)
    pos, faces = primitives.plane(6, rng=seed % 997) if kind == "plane" else primitives.icosphere(1)
    mesh = CrackMesh(pos, faces)
    mesh.stress[:] = rng.standard_normal(mesh.stress.shape) + rng.uniform(-1, 1)
    zeta, lam = _sep(mesh)
    ref = _reference_zeta(mesh, mesh.stress)
    # icosahedron vertices have isotropic fans (repeated top eigenvalue of T_n) → κ is
    # only accurate to ~1e-8 there; elsewhere agreement is ~1e-15
    tol = REPEATED_RTOL * np.abs(ref).max()
    assert_allclose(unpack_sym3(zeta), ref, atol=tol)
    assert_allclose(lam, np.linalg.eigvalsh(ref)[:, -1], atol=tol)
    N = mesh.n_vertices
    face_scale = rng.uniform(0.0, 2.0, mesh.n_faces)
    node_scale, node_area = np.zeros(N), np.zeros(N)  # area-weighted mean over the fan
    np.add.at(node_scale, mesh.faces, (mesh.area * face_scale)[:, None])
    np.add.at(node_area, mesh.faces, mesh.area[:, None])
    node_scale /= node_area
    residual = rng.standard_normal((N, 6))
    zeta2, lam2 = _sep(mesh, face_scale=face_scale, residual=residual)
    ref2 = ref * node_scale[:, None, None] + unpack_sym3(residual)
    assert_allclose(unpack_sym3(zeta2), ref2, atol=2 * tol)
    assert_allclose(lam2, np.linalg.eigvalsh(ref2)[:, -1], atol=2 * tol)


@pytest.mark.parametrize("kind", ["plane", "sphere"])
def test_fan_response_kappa(kind):
    """Normalisation of ζ (module notes): κ_n = λ_max(½ Σ_f A_f m(F_f G_fnᵀ)) per node,
    stored on the mesh at construction; recomputing it for a subset of vertices with
    incident_csr + fan_response reproduces it, and the CSR lists exactly each vertex's
    incident faces.  κ has length units (scales with the mesh)."""
    pos, faces = primitives.plane(7, rng=2) if kind == "plane" else primitives.icosphere(1)
    mesh = CrackMesh(pos, faces)
    N = mesh.n_vertices
    ref = np.linalg.eigvalsh(_reference_T(mesh))[:, -1]
    assert_allclose(mesh.kappa, ref, rtol=REPEATED_RTOL)
    ptr, inc = separation.incident_csr(mesh.faces, N)
    for v in range(N):
        incident = np.nonzero((faces == v).any(axis=1))[0]
        assert sorted(inc[ptr[v]:ptr[v + 1]].tolist()) == incident.tolist()
    verts = np.arange(0, N, 3, dtype=np.int64)
    sub_ptr = np.concatenate([[0], np.cumsum(ptr[verts + 1] - ptr[verts])]).astype(np.int64)
    sub_inc = np.concatenate([inc[ptr[v]:ptr[v + 1]] for v in verts]).astype(np.int64)
    kappa = np.full(N, -1.0)
    separation.fan_response(mesh.faces, mesh.W, verts, sub_ptr, sub_inc, kappa)
    assert_allclose(kappa[verts], mesh.kappa[verts], rtol=1e-14)
    assert np.all(np.delete(kappa, verts) == -1.0)
    assert_allclose(CrackMesh(pos * 10.0, faces).kappa, 10.0 * mesh.kappa, rtol=REPEATED_RTOL)


@settings(max_examples=15, deadline=None)
@given(seeds, st.floats(-1.0, 2.0))
def test_threshold_only_changes_nodes_that_cannot_fail(seed, tau):
    """separation_tensors(threshold=τ): nodes whose Gershgorin bound is ≤ τ get that bound
    instead of the exact v⁺ (an upper bound, still ≤ τ); the rest get the exact v⁺ and
    ζ is unchanged, so the same nodes exceed τ (§3.4: fail when v⁺ > τ), up to rounding
    for nodes with v⁺ = τ (e.g. τ = 0 and the out-of-plane eigenvalue of a flat node)."""
    rng = np.random.default_rng(seed)
    pos, faces = primitives.plane(8, rng=seed % 997)
    mesh = CrackMesh(pos, faces)
    s = rng.standard_normal(mesh.stress.shape) + 0.5
    z0, exact = _sep(mesh, s)
    z1, lam = _sep(mesh, s, threshold=tau)
    assert_array_equal(z1, z0)
    differ = (lam > tau) != (exact > tau)
    assert np.all(np.abs(exact[differ] - tau) < 1e-12)  # only v⁺ = τ up to rounding
    assert np.all(lam >= exact - 1e-12)
    assert_array_equal(lam[lam > tau], exact[lam > tau])
    a = np.abs(z0)
    gersh = np.maximum(np.maximum(z0[:, 0] + a[:, 3] + a[:, 5], z0[:, 1] + a[:, 3] + a[:, 4]),
                       z0[:, 2] + a[:, 4] + a[:, 5])  # Gershgorin bound of each row
    assert np.all(gersh >= exact - 1e-12)
    low, high = gersh < tau - 1e-12, gersh > tau + 1e-12
    assert_allclose(lam[low], gersh[low], rtol=1e-12, atol=1e-15)
    assert_array_equal(lam[high], exact[high])


# ------------------------------------------------------------ uniform tension

def test_equilateral_lattice_isotropic_tension():
    """§3.4 under isotropic tension c·I on a regular (equilateral) mesh: interior nodes
    have v⁺ = c (ζ = c·I in-plane), and a node on a straight free boundary has
    ζ = diag(c along the boundary, −c/3 across it, 0): v⁺ = c with n̂⁺ tangent to the
    boundary, i.e. the crack runs perpendicular to the free edge (§4.1)."""
    pos, faces = _tri_lattice(10)
    mesh = CrackMesh(pos, faces)
    c = 3.0
    mesh.stress[:] = _to_face_frames(mesh, c * ISO)
    zeta, lam = _sep(mesh)
    valence = np.array([len(mesh.vf[v]) for v in range(mesh.n_vertices)])
    interior = valence == 6
    assert interior.sum() >= 40
    assert_allclose(lam[interior], c, rtol=1e-12)
    assert_allclose(unpack_sym3(zeta[interior]),
                    np.broadcast_to(c * ISO, (interior.sum(), 3, 3)), atol=1e-12 * c)
    bottom = (np.abs(pos[:, 1]) < 1e-12) & (pos[:, 0] > 0.5) & (pos[:, 0] < 8.5)
    assert bottom.sum() == 8
    assert_allclose(lam[bottom], c, rtol=1e-12)
    assert_allclose(unpack_sym3(zeta[bottom]),
                    np.broadcast_to(np.diag([c, -c / 3, 0.0]), (8, 3, 3)), atol=1e-12 * c)
    v = _eigvecs(zeta, lam)[bottom]
    assert_allclose(np.abs(v[:, 0]), 1.0, atol=1e-9)


def test_tilted_lattice_isotropic_tension_exactly_c():
    """Module notes: under uniform isotropic tension every interior node has v⁺ = c
    exactly, on any mesh.  Same equilateral lattice as above, rotated rigidly so its
    normal is (0, −0.6, 0.8): ζ and T_n are in-plane isotropic (repeated top eigenvalue)."""
    pos, faces = _tri_lattice(8)
    R = np.array([[1.0, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]])
    mesh = CrackMesh(pos @ R.T, faces)
    n = R[:, 2]
    mesh.stress[:] = _to_face_frames(mesh, np.eye(3) - np.outer(n, n))
    _, lam = _sep(mesh)
    interior = np.array([len(mesh.vf[v]) for v in range(mesh.n_vertices)]) == 6
    assert_allclose(lam[interior], 1.0, rtol=1e-12)


def test_regular_right_triangle_grid_isotropic_tension():
    """§3.4 on primitives.plane(jitter=0) (all quads split along (1,1)).  Interior: the
    fan's opposite edges have normals ±x̂, ±ŷ (length h) and ±(x̂−ŷ)/√2 (length h√2), so
    ζ ∝ T_n ∝ x̂x̂ + ŷŷ + (√2/2)(x̂−ŷ)(x̂−ŷ)ᵀ and v⁺ = c with n̂⁺ ⟂ the diagonals.  A node on
    the free side x = +½ (3 faces): ζ_Eq3 = (c h/2)[[−½+√2/4, −√2/4], [−√2/4, ½+√2/4]],
    κ = (1+√2)h/4, so v⁺ = c(√2+√6)/(2(1+√2)) ≈ 0.800c and n̂⁺ is tilted ≈ 17.6° from the
    boundary tangent (a mesh-direction artefact of Eq. 3 on this grid)."""
    cells = 8
    pos, faces = primitives.plane(cells, jitter=0.0)
    mesh = CrackMesh(pos, faces)
    c = 1.0
    mesh.stress[:] = [c, c, 0.0]
    zeta, lam = _sep(mesh)
    bnd, corner = _plane_masks(pos)
    assert_allclose(lam[~bnd], c, rtol=1e-12)
    M = np.diag([1.0, 1.0, 0.0]) + np.sqrt(2) / 2 * np.outer([1, -1, 0], [1, -1, 0])
    assert_allclose(unpack_sym3(zeta[~bnd]),
                    np.broadcast_to(c * M / (1 + np.sqrt(2)), ((~bnd).sum(), 3, 3)), atol=1e-12)
    d = np.array([1.0, -1.0, 0.0]) / np.sqrt(2)
    assert_allclose(np.abs(_eigvecs(zeta, lam)[~bnd] @ d), 1.0, atol=1e-9)
    right = (pos[:, 0] > 0.5 - 1e-12) & ~corner
    assert right.sum() == cells - 1
    r2 = np.sqrt(2)
    Z = np.zeros((3, 3))
    Z[:2, :2] = 0.5 * c * np.array([[-0.5 + r2 / 4, -r2 / 4], [-r2 / 4, 0.5 + r2 / 4]])
    Z /= (1 + r2) / 4
    assert_allclose(unpack_sym3(zeta[right]), np.broadcast_to(Z, (right.sum(), 3, 3)),
                    atol=1e-12)
    assert_allclose(lam[right], c * (r2 + np.sqrt(6)) / (2 * (1 + r2)), rtol=1e-12)
    tilt = np.degrees(np.arccos(np.abs(_eigvecs(zeta, lam)[right][:, 1])))
    # eigenvector (Z_xy, v⁺ − Z_xx) of the 2×2 block: tan(tilt from ŷ) = √2 / (√6 + 2)
    # (≈ 17.63°; the test's own constant, so it is not asserted on its own)
    assert_allclose(tilt, np.degrees(np.arctan(r2 / (np.sqrt(6) + 2))), atol=1e-6)


@pytest.mark.parametrize("cells", [20, 40])
def test_isotropic_tension_jittered_plane(cells):
    """§3.4 under isotropic tension c·I on a jittered plane.  At interior nodes Σf = 0, so
    ζ_Eq3 = ½Σm(f) = c·T_n exactly and, after dividing by κ_n = λ_max(T_n), v⁺ = c at every
    interior node whatever the fan's shape; ζ has no out-of-plane part.  Free straight-
    boundary nodes (not corners) have v⁺ ≈ c (median within 25 %, all in (0.5c, c]) and
    n̂⁺ close to the boundary tangent (median angle < 15°, all < 35°; ≈ 9–12° measured):
    cracks meet a free boundary at about right angles."""
    pos, faces = primitives.plane(cells, rng=cells)
    mesh = CrackMesh(pos, faces)
    c = 2.0
    mesh.stress[:] = _to_face_frames(mesh, c * ISO)
    zeta, lam = _sep(mesh)
    Z = unpack_sym3(zeta)
    bnd, corner = _plane_masks(pos)
    T = _reference_T(mesh)
    assert_allclose(Z[~bnd] * mesh.kappa[~bnd, None, None] / c, T[~bnd],
                    atol=1e-12 * np.abs(T).max())
    assert_allclose(Z[~bnd][:, 2, :], 0.0, atol=1e-12 * c)
    assert_allclose(lam[~bnd], c, rtol=1e-9)
    side = bnd & ~corner
    assert abs(np.median(lam[side]) / c - 1) < 0.25
    assert np.all((lam[side] > 0.5 * c) & (lam[side] <= c * (1 + 1e-9)))
    v = _eigvecs(zeta, lam)
    on_x = np.abs(pos[:, 0]) > 0.5 - 1e-12  # tangent ŷ on x = ±½, x̂ on y = ±½
    tangent_comp = np.where(on_x, np.abs(v[:, 1]), np.abs(v[:, 0]))[side]
    angle = np.degrees(np.arccos(np.clip(tangent_comp, 0, 1)))
    assert np.median(angle) < 15.0
    assert angle.max() < 35.0


@settings(max_examples=10, deadline=None)
@given(st.floats(0.0, np.pi), st.floats(0.1, 10.0))
def test_uniaxial_tension(theta, c):
    """§3.4 / §4.2.1 uniaxial tension σ = c e⊗e (e in-plane, Eᵀ(c e eᵀ)E per face): every
    interior force is parallel to e and Σf = 0, so ζ = (c/2)·Σ A|e·∇φ|/κ · e eᵀ exactly:
    n̂⁺ = ±e at every interior node (the crack opens against the pull) and v⁺ has exactly
    that value; its median is ≈ 1.1c (4c/π ≈ 1.27c for a perfectly isotropic fan)."""
    pos, faces = primitives.plane(16, rng=5)
    mesh = CrackMesh(pos, faces)
    e = np.array([np.cos(theta), np.sin(theta), 0.0])
    mesh.stress[:] = _to_face_frames(mesh, c * np.outer(e, e))
    zeta, lam = _sep(mesh)
    bnd, _ = _plane_masks(pos)
    N = mesh.n_vertices
    grad = np.einsum("frk,fnk->fnr", mesh.frames, mesh.G)  # world ∇φ_n per face
    num = np.zeros(N)
    np.add.at(num, mesh.faces, mesh.area[:, None] * np.abs(grad @ e))
    expected = 0.5 * c * num / mesh.kappa
    assert_allclose(lam[~bnd], expected[~bnd], rtol=1e-11)
    assert_allclose(unpack_sym3(zeta[~bnd]), expected[~bnd, None, None] * np.outer(e, e),
                    atol=1e-11 * c)
    v = _eigvecs(zeta, lam)[~bnd]
    assert_allclose(np.abs(v @ e), 1.0, atol=1e-9)
    assert 0.9 * c < np.median(lam[~bnd]) < 4 * c / np.pi


def test_pure_compression():
    """§3.4: pure compression σ = −c·I produces no tensile separation at interior nodes:
    Σf⁻ = 0 there, so ζ = −½ Σ m(f⁻) ⪯ 0 and v⁺ = 0 (the out-of-plane direction), both
    in-plane eigenvalues clearly negative.  At a straight free boundary of the equilateral
    lattice Eq. 3 gives ζ = diag(−c, +c/3, 0): v⁺ = c/3 > 0 with n̂⁺ along the boundary
    normal — a compressed free edge can split parallel to itself when τ < c/3."""
    pos, faces = primitives.plane(20, rng=9)
    mesh = CrackMesh(pos, faces)
    c = 5.0
    mesh.stress[:] = _to_face_frames(mesh, -c * ISO)
    zeta, lam = _sep(mesh)
    bnd, _ = _plane_masks(pos)
    assert np.all(lam[~bnd] <= 1e-12 * c)
    ev = np.linalg.eigvalsh(unpack_sym3(zeta[~bnd]))
    assert np.all(ev[:, :2] < -0.2 * c)
    pos, faces = _tri_lattice(8)
    mesh = CrackMesh(pos, faces)
    zeta, lam = _sep(mesh, _to_face_frames(mesh, -c * ISO))
    bottom = (np.abs(pos[:, 1]) < 1e-12) & (pos[:, 0] > 0.5) & (pos[:, 0] < 6.5)
    assert_allclose(unpack_sym3(zeta[bottom]),
                    np.broadcast_to(np.diag([-c, c / 3, 0.0]), (bottom.sum(), 3, 3)),
                    atol=1e-12 * c)
    assert_allclose(lam[bottom], c / 3, rtol=1e-12)


@settings(max_examples=15, deadline=None)
@given(seeds)
def test_sign_flip_antisymmetry(seed):
    """Eq. 3 weighs tension and compression with opposite signs: for a stress field that is
    tensile (σ ⪰ 0) in every element, ζ(−σ) = −ζ(σ) at every node."""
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
    """§3.4: ζ is assembled from world forces (Eq. 1) and κ is rotation invariant, so
    rotating the mesh by R with the per-frame stress unchanged gives ζ' = R ζ Rᵀ: the same
    v⁺ and rotated eigenvectors (|n̂'·Rn̂| = 1 where the top eigenvalue is separated)."""
    rng = np.random.default_rng(seed)
    R = _rotation(rng)
    pos, faces = primitives.plane(8, rng=seed % 997)
    a = CrackMesh(pos, faces)
    b = CrackMesh(pos @ R.T + rng.uniform(-3, 3, 3), faces)
    assert_allclose(b.kappa, a.kappa, rtol=1e-9)
    s = rng.standard_normal(a.stress.shape) + 0.5
    za, la = _sep(a, s)
    zb, lb = _sep(b, s)
    tol = 1e-8 * np.abs(za).max()
    assert_allclose(unpack_sym3(zb), R @ unpack_sym3(za) @ R.T, atol=tol)
    assert_allclose(lb, la, atol=tol)
    ev = np.linalg.eigvalsh(unpack_sym3(za))
    ok = (ev[:, 2] - ev[:, 1]) > 1e-3 * np.abs(ev).max()
    assert ok.sum() > 0.5 * len(ok)
    va, vb = _eigvecs(za, la)[ok], _eigvecs(zb, lb)[ok]
    assert_allclose(np.abs(np.einsum("ni,ni->n", vb, va @ R.T)), 1.0, atol=1e-6)


def test_resolution_and_scale_independence():
    """§3.4 with the κ normalisation (module notes): v⁺ is in stress units, so the same
    uniform tension gives the same v⁺ on plane(20) and plane(60) (interior: exactly c;
    free-boundary and uniaxial-tension medians within 10 %), and exactly the same ζ when
    the mesh is scaled by 1000: the toughness τ does not depend on mesh size."""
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
    assert_allclose(med[20][0], 1.0, rtol=1e-9)
    assert_allclose(med[20], med[60], rtol=0.1)
    pos, faces = primitives.plane(10, rng=2)
    s = np.random.default_rng(0).standard_normal((len(faces), 3))
    z1, _ = _sep(CrackMesh(pos, faces), s)
    z2, _ = _sep(CrackMesh(pos * 1000.0, faces), s)
    assert_allclose(z2, z1, atol=1e-11 * np.abs(z1).max())


# ------------------------------------------------------------ 3×3 eigen-solvers

unit = st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False).map(
    lambda x: 0.0 if abs(x) < 1e-12 else x)
# ζ is in stress units; values far below 1e-6 only probe float under/overflow
moderate = st.floats(-5.0, 5.0, allow_nan=False).map(lambda x: 0.0 if abs(x) < 1e-6 else x)


def _check_top_eigenpair(z6: np.ndarray):
    """v⁺ against eigvalsh (to 1e-12·‖ζ‖ when the top eigenvalue is separated by 1e-3·‖ζ‖,
    else to REPEATED_RTOL) and the eigenvector's residual ‖ζv − v⁺v‖ (1e-9·‖ζ‖, resp.
    REPEATED_RTOL·‖ζ‖)."""
    A = unpack_sym3(z6)
    nrm = np.abs(A).max()
    w = np.linalg.eigvalsh(A)
    lam = sym3_max_eigenvalue(z6)
    separated = w[-1] - w[-2] > 1e-3 * nrm
    assert abs(lam - w[-1]) <= (1e-12 if separated else REPEATED_RTOL) * nrm
    v = sym3_eigenvector(z6, lam)
    assert_allclose(np.linalg.norm(v), 1.0, atol=1e-12)
    assert np.linalg.norm(A @ v - w[-1] * v) <= (1e-9 if separated else REPEATED_RTOL) * nrm
    return lam, v, w, separated


@settings(max_examples=50, deadline=None)
@given(st.lists(unit, min_size=6, max_size=6), st.sampled_from([1e-6, 1.0, 1e6]))
def test_sym3_random_matches_eigh(vals, scale):
    """§3.4 eigendecomposition of ζ: the closed-form largest eigenvalue equals
    numpy.linalg.eigh's, the eigenvector is a unit vector with residual ‖ζv − v⁺v‖ ≈ 0,
    and it is ± eigh's eigenvector when the top eigenvalue is well separated."""
    z6 = scale * np.array(vals)
    lam, v, w, separated = _check_top_eigenpair(z6)
    if separated and np.abs(z6).max() > 0:
        u = np.linalg.eigh(unpack_sym3(z6))[1][:, -1]
        assert_allclose(abs(v @ u), 1.0, atol=1e-8)


@settings(max_examples=50, deadline=None)
@given(seeds, moderate, moderate)
def test_sym3_repeated_eigenvalues(seed, lam_rep, lam_single):
    """§3.4 degenerate ζ: for Q diag(a, a, b) Qᵀ the largest eigenvalue is max(a, b) (to
    ~1e-8 relative before the Rayleigh refinement when a is the top one); when the repeated a is
    the largest, any unit vector of its 2-D eigenspace is acceptable (checked: orthogonal
    to the b-eigenvector); otherwise the eigenvector is ± the b-eigenvector."""
    rng = np.random.default_rng(seed)
    Q = _rotation(rng)
    A = Q @ np.diag([lam_rep, lam_rep, lam_single]) @ Q.T
    lam, v, w, _ = _check_top_eigenpair(_pack3(A))
    nrm = max(abs(lam_rep), abs(lam_single))
    assert abs(lam - max(lam_rep, lam_single)) <= REPEATED_RTOL * nrm + 1e-14
    gap = lam_rep - lam_single
    if gap > 1e-6 * nrm:
        assert abs(v @ Q[:, 2]) < 1e-6
    elif -gap > 1e-6 * nrm:
        assert_allclose(abs(v @ Q[:, 2]), 1.0, atol=1e-9)


def test_sym3_repeated_top_eigenvalue_full_precision():
    """§3.4: the in-plane isotropic tensor of a tilted flat node, ζ = I − n nᵀ (eigenvalues
    1, 1, 0), has v⁺ = 1; numpy.linalg.eigvalsh gets it to 1e-16."""
    n = np.array([0.0, 0.6, 0.8])
    z6 = _pack3(np.eye(3) - np.outer(n, n))
    assert abs(np.linalg.eigvalsh(unpack_sym3(z6))[-1] - 1.0) < 1e-15
    assert abs(sym3_max_eigenvalue(z6) - 1.0) < 1e-12


@pytest.mark.parametrize("diag", [(1.0, 1.0, 0.0), (0.0, 1.0, 1.0), (1.0, 0.0, 1.0),
                                  (2.0, 2.0, 2.0), (0.0, 0.0, 0.0), (-1.0, -1.0, -3.0)])
def test_sym3_diagonal_degenerate(diag):
    """§3.4: diagonal ζ with repeated largest eigenvalue (e.g. diag(1,1,0), the in-plane
    isotropic tensor of a flat node in z = 0) gives v⁺ = max exactly and a unit
    eigenvector inside that eigenspace."""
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
    assert_allclose(_pack3(unpack_sym3(z)), z)
    n = np.array([2.0, 3.0, 6.0]) / 7.0
    assert_allclose(unpack_sym3(pack_outer(n, 2.5)), 2.5 * np.outer(n, n), atol=1e-15)


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10))
@settings(max_examples=200, deadline=None)
def test_split_stress_is_the_eigen_split(a, b, c):
    """The chunked kernel's σ = σ⁺ + σ⁻ (no eigen-decomposition for definite stresses,
    half-angle form otherwise) equals the split by numpy's eigenvectors: σ⁺ keeps the
    positive eigenvalues, σ⁻ the negative ones, and the flags name the nonzero parts."""
    p11, p22, p12, n11, n22, n12, parts = separation.split_stress(a, b, c)
    lam, vec = np.linalg.eigh(np.array([[a, c], [c, b]]))
    plus = (vec * np.maximum(lam, 0.0)) @ vec.T
    minus = (vec * np.minimum(lam, 0.0)) @ vec.T
    tol = 1e-12 * max(1.0, abs(a), abs(b), abs(c))
    assert_allclose([[p11, p12], [p12, p22]], plus, rtol=0, atol=tol)
    assert_allclose([[n11, n12], [n12, n22]], minus, rtol=0, atol=tol)
    assert bool(parts & 1) == (lam.max() > tol) or abs(lam.max()) <= tol
    assert bool(parts & 2) == (lam.min() < -tol) or abs(lam.min()) <= tol
