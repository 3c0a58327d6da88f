"""Nodal forces (Eq. 1, §3.3) and first-order stress relaxation (Eqs. 4–9, §4.1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from sim import CrackMesh, primitives
from sim import relax

SETTINGS = dict(max_examples=30, deadline=None)
seeds = st.integers(0, 2**32 - 1)


# ----------------------------------------------------------------------------- helpers

from physics_helpers import rotation as _rotation  # noqa: E402
from physics_helpers import to_face_frames as _to_face_frames  # noqa: E402
from physics_helpers import unpack2 as _unpack2  # noqa: E402


def _forces(mesh: CrackMesh, stress=None) -> np.ndarray:
    out = np.zeros((mesh.n_vertices, 3))
    relax.nodal_forces(mesh.faces, mesh.W, mesh.stress if stress is None else stress,
                       mesh.n_vertices, out)
    return out


def _relax(mesh: CrackMesh, dt: float, n: int, rate=None, disp=None) -> np.ndarray:
    g = np.zeros((mesh.n_vertices, 3))
    relax.relax_steps(mesh.faces, mesh.W, mesh.stress, mesh.fixed, mesh.n_vertices, dt, n,
                      rate, g, disp)
    return g


def _stable_dt(mesh: CrackMesh, safety: float = 0.5) -> float:
    return relax.stable_dt(mesh.faces, mesh.W, mesh.fixed, mesh.n_vertices, safety)


def _boundary_edges(faces: np.ndarray) -> list[tuple[int, int]]:
    """Directed boundary edges (a → b as traversed by their single CCW face)."""
    count: dict[tuple[int, int], int] = {}
    for f in faces:
        for k in range(3):
            a, b = int(f[k]), int(f[(k + 1) % 3])
            key = (min(a, b), max(a, b))
            count[key] = count.get(key, 0) + 1
    out = []
    for f in faces:
        for k in range(3):
            a, b = int(f[k]), int(f[(k + 1) % 3])
            if count[(min(a, b), max(a, b))] == 1:
                out.append((a, b))
    return out


def _boundary_mask(faces: np.ndarray, n: int) -> np.ndarray:
    m = np.zeros(n, bool)
    for a, b in _boundary_edges(faces):
        m[a] = m[b] = True
    return m


def _triangle_mesh(p: np.ndarray, fixed=None) -> CrackMesh:
    return CrackMesh(p, np.array([[0, 1, 2]]), fixed=fixed)


def _quality(p: np.ndarray) -> float:
    n = np.cross(p[1] - p[0], p[2] - p[0])
    e = max(np.sum((p[(k + 1) % 3] - p[k]) ** 2) for k in range(3))
    return float(np.linalg.norm(n) / e) if e > 0 else 0.0


def _random_triangle(rng: np.random.Generator) -> np.ndarray:
    while True:
        p = rng.uniform(-2, 2, (3, 3)) + rng.uniform(-5, 5, 3)
        if _quality(p) > 0.1:
            return p


def _dense_K(mesh: CrackMesh) -> np.ndarray:
    N = mesh.n_vertices
    K = np.zeros((3 * N, 3 * N))
    u = np.zeros((N, 3))
    out = np.zeros((N, 3))
    for i in range(3 * N):
        u[:] = 0.0
        u.flat[i] = 1.0
        relax.stiffness_apply(mesh.faces, mesh.W, mesh.fixed, N, u, out)
        K[:, i] = out.ravel()
    return K


# ------------------------------------------------------------------------ forces (Eq. 1)

@settings(**SETTINGS)
@given(seeds)
def test_eq1_literal_single_triangle(seed):
    """§3.3 Eq. 1 written out, f_[i] = −A Σ_j p_[j] Σ_k Σ_l β_jl β_ik σ_kl with β from the
    inverse of Eq. 2 in the paper's frame, equals nodal_forces on a random 3-D triangle.
    The element forces sum to zero and carry no net moment (Σ p_i × f_i = 0, σ symmetric)."""
    rng = np.random.default_rng(seed)
    p = _random_triangle(rng)
    mesh = _triangle_mesh(p)
    s = rng.standard_normal(3)
    mesh.stress[0] = s
    sig = _unpack2(s)
    E = mesh.frames[0]
    m = (p - p[0]) @ E
    beta = np.linalg.inv(np.vstack([m.T, np.ones(3)]))
    A = 0.5 * np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0]))
    f_lit = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            for k in range(2):
                for l in range(2):
                    f_lit[i] -= A * p[j] * beta[j, l] * beta[i, k] * sig[k, l]
    f = _forces(mesh)
    scale = np.abs(f_lit).max()
    assert scale > 0
    assert_allclose(f, f_lit, atol=1e-10 * scale)
    assert_allclose(f.sum(axis=0), 0.0, atol=1e-12 * scale)
    assert_allclose(np.cross(p, f).sum(axis=0), 0.0, atol=1e-11 * scale * np.abs(p).max())


@settings(**SETTINGS)
@given(seeds)
def test_element_forces_sum_to_zero_on_mesh(seed):
    """Eq. 1: every element's three forces sum to zero (Σ_i G_i = 0), so the total force
    on any mesh is zero for any stress field (checked on an icosphere, random stresses)."""
    rng = np.random.default_rng(seed)
    pos, faces = primitives.icosphere(1)
    mesh = CrackMesh(pos, faces)
    mesh.stress[:] = rng.standard_normal(mesh.stress.shape)
    f = _forces(mesh)
    assert_allclose(f.sum(axis=0), 0.0, atol=1e-12 * np.abs(f).max())
    assert np.abs(f).max() > 0


@settings(max_examples=15, deadline=None)
@given(seeds, st.floats(0.1, 10.0))
def test_uniform_stress_traction_balance(seed, c):
    """§3.3 Eq. 1 for a constant world stress S on a flat jittered plane: Σ_f A_f ∇φ_i =
    ∮ φ_i n̂ ds, so interior nodes get zero net force and a boundary node gets
    f_i = −S Σ_e n̂_e L_e / 2 over its boundary edges (outward normals n̂_e, lengths L_e).
    On the free edge x = +½ with S = c·I: f = −c (L₁ + L₂)/2 · x̂ (tension pulls inward)."""
    rng = np.random.default_rng(seed)
    pos, faces = primitives.plane(12, rng=seed % 1000)
    mesh = CrackMesh(pos, faces)
    N = mesh.n_vertices
    a = rng.standard_normal((2, 2))
    S = np.zeros((3, 3))
    S[:2, :2] = a + a.T
    for Sw in (c * np.diag([1.0, 1.0, 0.0]), S):
        mesh.stress[:] = _to_face_frames(mesh, Sw)
        f = _forces(mesh)
        expected = np.zeros((N, 3))
        for u, w in _boundary_edges(faces):
            d = pos[w] - pos[u]
            half_n_len = 0.5 * np.array([d[1], -d[0], 0.0])  # outward normal × L / 2
            expected[u] -= Sw @ half_n_len
            expected[w] -= Sw @ half_n_len
        typical = np.abs(Sw).max() * mesh.mean_edge_length
        assert_allclose(f, expected, atol=1e-12 * typical)
        bnd = _boundary_mask(faces, N)
        assert_allclose(f[~bnd], 0.0, atol=1e-12 * typical)
    # explicit check of one free vertex on the straight edge x = +0.5, isotropic c·I
    mesh.stress[:] = _to_face_frames(mesh, c * np.diag([1.0, 1.0, 0.0]))
    f = _forces(mesh)
    on_edge = np.nonzero((pos[:, 0] > 0.5 - 1e-12) & (np.abs(pos[:, 1]) < 0.5 - 1e-12))[0]
    h = 1.0 / 12
    for v in on_edge:
        assert_allclose(f[v], [-c * h, 0.0, 0.0], atol=1e-12 * c)  # (h/2 + h/2) · c


@settings(max_examples=20, deadline=None)
@given(seeds)
def test_rigid_rotation_rotates_forces(seed):
    """§3.3: stress lives in each element's frame, Eq. 1 returns world forces.  Rotating
    the whole mesh by R (frames rotate with it) and keeping the per-frame stress gives
    f' = R f at every node."""
    rng = np.random.default_rng(seed)
    R = _rotation(rng)
    pos, faces = primitives.plane(6, rng=seed % 1000)
    a, b = CrackMesh(pos, faces), CrackMesh(pos @ R.T + rng.standard_normal(3), faces)
    assert_allclose(b.frames, np.einsum("rs,fsk->frk", R, a.frames), atol=1e-12)
    s = rng.standard_normal(a.stress.shape)
    a.stress[:] = s
    b.stress[:] = s
    fa, fb = _forces(a), _forces(b)
    assert_allclose(fb, fa @ R.T, atol=1e-11 * np.abs(fa).max())


# --------------------------------------------------------------- relaxation (Eqs. 4–9)

def _green_strain(p: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Eq. 5 with Eq. 7: ε = ½ (FᵀF − I), F = Σ_k p_k G_kᵀ (local coordinates u)."""
    F = p.T @ G
    return 0.5 * (F.T @ F - np.eye(2))


@settings(**SETTINGS)
@given(seeds, st.integers(0, 3))
def test_single_step_matches_eq9(seed, moving):
    """§4.1 Eqs. 4, 8, 9 on one triangle: one relax step adds Δσ = Δt·½(FᵀD + DᵀF),
    D = Σ_n g_n G_nᵀ, with g from Eq. 1 (nodal_forces).  Δσ is the symmetric derivative
    of Green's strain (Eq. 5) along Δp = Δt g, checked by a central finite difference;
    with all but one node fixed it is the single-node term ∂ε/∂p_[n] Δp_[n] of Eq. 9."""
    rng = np.random.default_rng(seed)
    p = _random_triangle(rng)
    fixed = None if moving == 3 else np.array([k != moving for k in range(3)])
    mesh = _triangle_mesh(p, fixed)
    s0 = rng.standard_normal(3)
    mesh.stress[0] = s0
    G, F = mesh.G[0].copy(), mesh.F[0].copy()
    g = _forces(mesh)
    if fixed is not None:
        g[fixed] = 0.0
    dt = 0.05 / (mesh.area[0] * np.abs(G).max() ** 2)
    D = g.T @ G  # Σ_n g_n G_nᵀ, 3×2
    dsig = dt * 0.5 * (F.T @ D + D.T @ F)
    g_out = _relax(mesh, dt, 1)
    assert_allclose(g_out, g, rtol=1e-13, atol=1e-14 * np.abs(g).max())
    got = _unpack2(mesh.stress[0]) - _unpack2(s0)
    scale = np.abs(dsig).max()
    assert scale > 0
    assert_allclose(got, dsig, atol=1e-10 * scale)
    h = 1e-6
    fd = (_green_strain(p + h * dt * g, G) - _green_strain(p - h * dt * g, G)) / (2 * h)
    assert_allclose(fd, dsig, atol=1e-6 * scale)


def test_eq8_jacobian_is_symmetric_derivative_of_green_strain():
    """§4.1 Eq. 8 (as corrected in sim.relax): ∂ε_ij/∂p_[n]r = ½(F_ri G_nj + G_ni F_rj),
    checked entry by entry against finite differences of Eq. 5 for every node and
    direction; the derivative is symmetric in (i, j), unlike Eq. 8 as printed."""
    rng = np.random.default_rng(7)
    p = _random_triangle(rng)
    mesh = _triangle_mesh(p)
    G, F = mesh.G[0], mesh.F[0]
    h = 1e-6
    for n in range(3):
        for r in range(3):
            dp = np.zeros((3, 3))
            dp[n, r] = h
            fd = (_green_strain(p + dp, G) - _green_strain(p - dp, G)) / (2 * h)
            J = 0.5 * (np.outer(F[r], G[n]) + np.outer(G[n], F[r]))
            assert_allclose(fd, J, atol=1e-8 * np.abs(G).max())
            assert_allclose(J, J.T)


def test_relax_with_single_unfixed_vertex_uses_eq9_per_node():
    """§4.1 Eq. 9 on a small plane: with a random stress field and a fixed mask on part of
    the boundary, one relax step equals Σ_faces Δt·sym(Fᵀ Σ_n g_n G_nᵀ) where g is the
    Eq. 1 force with fixed nodes zeroed (§4.1 fixed boundaries)."""
    rng = np.random.default_rng(3)
    pos, faces = primitives.plane(5, rng=3)
    fixed = pos[:, 0] < -0.5 + 1e-12
    mesh = CrackMesh(pos, faces, fixed=fixed)
    assert_array_equal(mesh.fixed, fixed)
    s0 = rng.standard_normal(mesh.stress.shape)
    mesh.stress[:] = s0
    g = _forces(mesh)
    g[fixed] = 0.0
    dt = 0.01
    D = np.einsum("fnr,fnk->frk", g[faces], mesh.G)
    FD = np.einsum("frk,frl->fkl", mesh.F, D)
    dsig = dt * 0.5 * (FD + np.swapaxes(FD, 1, 2))
    disp = np.zeros((mesh.n_vertices, 3))
    _relax(mesh, dt, 1, disp=disp)
    assert_allclose(_unpack2(mesh.stress) - _unpack2(s0), dsig, atol=1e-13)
    assert_allclose(disp, dt * g, atol=1e-15)  # Eq. 4, Δp = Δt g accumulated


@settings(max_examples=10, deadline=None)
@given(seeds, st.sampled_from(["plane", "sphere"]))
def test_energy_never_increases(seed, kind):
    """§4.1 relaxation is a diffusion / gradient flow: with the step from stable_dt the
    elastic energy Σ_f A_f |σ_f|² never increases over 200 forward-Euler steps from a
    random initial stress (jittered plane with free boundary, closed icosphere), and it
    does decrease."""
    rng = np.random.default_rng(seed)
    if kind == "plane":
        pos, faces = primitives.plane(12, rng=seed % 1000)
    else:
        pos, faces = primitives.icosphere(2)
    mesh = CrackMesh(pos, faces)
    mesh.stress[:] = rng.standard_normal(mesh.stress.shape)
    dt = _stable_dt(mesh)
    e = [relax.elastic_energy(mesh.stress, mesh.area)]
    for _ in range(200):
        _relax(mesh, dt, 1)
        e.append(relax.elastic_energy(mesh.stress, mesh.area))
    e = np.array(e)
    assert np.all(np.diff(e) <= 1e-12 * e[0]), np.diff(e).max()
    assert e[-1] < 0.9 * e[0]


def test_elastic_energy_is_area_weighted_frobenius_norm():
    """§4.1 energy used for stability: Σ_f A_f σ:σ with the packed off-diagonal counted twice."""
    stress = np.array([[1.0, 2.0, 3.0], [-1.0, 0.5, 0.0]])
    area = np.array([2.0, 4.0])
    expected = 2.0 * (1 + 4 + 2 * 9) + 4.0 * (1 + 0.25)
    assert_allclose(relax.elastic_energy(stress, area), expected, rtol=1e-15)


def test_free_boundary_relieves_normal_stress_interior_keeps_it():
    """§4.1: free boundaries need no special treatment, yet relaxation relieves the stress
    components perpendicular to them.  Uniform c·I on plane(40), 100 steps (simulated time
    ≈ 8, relief reaches a few element rings): near the boundary (centroid within one edge
    length) the boundary-normal stress σ_nn falls below 0.3c and mean |σ| below 0.75c,
    while the central 20 % of the domain keeps c·I to 1e-3."""
    pos, faces = primitives.plane(40, rng=0)
    mesh = CrackMesh(pos, faces)
    c = 2.0
    mesh.stress[:] = [c, c, 0.0]
    dt = _stable_dt(mesh)
    _relax(mesh, dt, 100)
    cen = mesh.centroids()[:, :2]
    h = mesh.mean_edge_length
    near = (0.5 - np.abs(cen).max(axis=1)) < h
    center = np.abs(cen).max(axis=1) < 0.1
    assert near.sum() > 100 and center.sum() > 50
    Sw = np.einsum("fik,fkl,fjl->fij", mesh.frames, _unpack2(mesh.stress), mesh.frames)
    ax = np.argmax(np.abs(cen), axis=1)  # the nearest boundary's normal axis
    snn = Sw[np.arange(len(ax)), ax, ax]
    mag = np.linalg.norm(_unpack2(mesh.stress), axis=(1, 2)) / np.sqrt(2)  # c for c·I
    assert snn[near].mean() < 0.3 * c
    assert mag[near].mean() < 0.75 * c
    assert_allclose(mesh.stress[center], np.broadcast_to([c, c, 0.0], (center.sum(), 3)),
                    atol=1e-3 * c)


@settings(max_examples=10, deadline=None)
@given(seeds)
def test_fixed_boundary(seed):
    """§4.1 fixed boundaries: net force is zeroed at fixed vertices (g returned by
    relax_steps is exactly 0 there, and their accumulated displacement stays 0).  A
    constant stress has zero force at interior nodes (Eq. 1), so on a plane whose whole
    boundary is fixed any uniform stress (c·I or an arbitrary constant world tensor) is an
    equilibrium: unchanged to 1e-10 after 50 steps."""
    rng = np.random.default_rng(seed)
    pos, faces = primitives.plane(10, rng=seed % 1000)
    bnd = _boundary_mask(faces, len(pos))
    mesh = CrackMesh(pos, faces, fixed=bnd)
    assert_array_equal(mesh.fixed, bnd)
    dt = _stable_dt(mesh)
    # random stress: g zero at fixed vertices, nonzero elsewhere
    mesh.stress[:] = rng.standard_normal(mesh.stress.shape)
    disp = np.zeros((mesh.n_vertices, 3))
    g = _relax(mesh, dt, 3, disp=disp)
    assert np.all(g[bnd] == 0.0) and np.all(disp[bnd] == 0.0)
    assert np.abs(g[~bnd]).max() > 0
    a = rng.standard_normal((2, 2))
    S = np.zeros((3, 3))
    S[:2, :2] = a + a.T
    for Sw in (1.5 * np.diag([1.0, 1.0, 0.0]), S):
        s0 = _to_face_frames(mesh, Sw)
        mesh.stress[:] = s0
        _relax(mesh, dt, 50)
        assert_allclose(mesh.stress, s0, atol=1e-10 * np.abs(Sw).max())


def test_rate_is_added_per_unit_time():
    """§4.2 shrinkage cδ added during relaxation (`rate`, per unit simulated time): on a
    fully fixed plane uniform stress stays an equilibrium, so after n steps σ = σ₀ +
    n·Δt·rate exactly (up to rounding)."""
    pos, faces = primitives.plane(6, rng=1)
    mesh = CrackMesh(pos, faces, fixed=_boundary_mask(faces, len(pos)))
    mesh.stress[:] = [1.0, 1.0, 0.0]
    rate = np.tile([0.5, 0.5, 0.0], (mesh.n_faces, 1))
    dt = _stable_dt(mesh)
    _relax(mesh, dt, 20, rate=rate)
    assert_allclose(mesh.stress, np.broadcast_to([1 + 10 * dt, 1 + 10 * dt, 0.0],
                                                 mesh.stress.shape), atol=1e-10)


# ---------------------------------------------------------------------- step size

@pytest.mark.parametrize("kind", ["plane", "sphere", "fixed"])
def test_stable_dt_is_stable_dense(kind):
    """§4.1 stability of forward Euler: K = Cᵀ A C (stiffness_apply) is symmetric PSD,
    K u = −g(σ = C u) ties it to Eq. 1 and Eq. 9, the power-iteration estimate matches the
    dense λ_max, λ_max ≤ the Gershgorin bound (which has its documented form), and
    stable_dt (safety ½) gives ½ < Δt λ_max ≤ 1."""
    if kind == "sphere":
        pos, faces = primitives.icosphere(1)
        fixed = None
    else:
        pos, faces = primitives.plane(7, rng=4)
        fixed = _boundary_mask(faces, len(pos)) if kind == "fixed" else None
    mesh = CrackMesh(pos, faces, fixed=fixed)
    N = mesh.n_vertices
    K = _dense_K(mesh)
    assert_allclose(K, K.T, atol=1e-12)
    ev = np.linalg.eigvalsh(K)
    assert ev.min() > -1e-10
    lam = ev.max()
    est = relax.max_stiffness_eigenvalue(mesh.faces, mesh.W, mesh.fixed, N)
    assert est <= lam * (1 + 1e-9) and est > 0.9 * lam
    gb = relax.gershgorin_bound(mesh.faces, mesh.W, mesh.fixed, N)
    assert gb >= lam * (1 - 1e-12)
    # the documented bound: max over free n of Σ_f A_f ‖F_f‖²_F ‖G_fn‖ Σ_m ‖G_fm‖
    gn = np.linalg.norm(mesh.G, axis=2)
    row = np.zeros(N)
    per_face = mesh.area * np.sum(mesh.F**2, axis=(1, 2)) * gn.sum(axis=1)
    np.add.at(row, faces, per_face[:, None] * gn)
    assert_allclose(gb, row[~mesh.fixed].max(), rtol=1e-12)
    dt = _stable_dt(mesh)
    assert dt * lam <= 1.0 + 1e-9
    assert dt * lam > 0.5  # not needlessly small
    # K u = −g(σ(u)): the strain of a displacement, fed back through Eq. 1
    rng = np.random.default_rng(0)
    u = rng.standard_normal((N, 3))
    u[mesh.fixed] = 0.0
    D = np.einsum("fnr,fnk->frk", u[faces], mesh.G)
    FD = np.einsum("frk,frl->fkl", mesh.F, D)
    eps = 0.5 * (FD + np.swapaxes(FD, 1, 2))
    g = _forces(mesh, np.column_stack([eps[:, 0, 0], eps[:, 1, 1], eps[:, 0, 1]]))
    g[mesh.fixed] = 0.0
    assert_allclose(K @ u.ravel(), -g.ravel(), atol=1e-12 * np.abs(g).max())


@pytest.mark.parametrize("s", [1e-3, 1e3])
def test_stable_dt_independent_of_mesh_scale(s):
    """§4.1 / sim.relax notes: K's entries scale as A|G|² ~ 1, so Δt is dimensionless and
    the same for the mesh scaled by 1000 or 0.001 (to 1e-9 relative)."""
    pos, faces = primitives.plane(12, rng=2)
    dt0 = _stable_dt(CrackMesh(pos, faces))
    dt1 = _stable_dt(CrackMesh(pos * s, faces))
    assert_allclose(dt1, dt0, rtol=1e-9)


def test_stable_dt_independent_of_resolution_regular():
    """sim.relax notes: the stable step does not depend on element size, only on shape.
    Unjittered plane(20) and plane(80) (same shapes, 16× the elements) give Δt within a
    factor 1.5 (in fact within a few %)."""
    a = _stable_dt(CrackMesh(*primitives.plane(20, jitter=0.0)))
    b = _stable_dt(CrackMesh(*primitives.plane(80, jitter=0.0)))
    assert 1 / 1.5 < a / b < 1.5


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_stable_dt_resolution_jittered(seed):
    """sim.relax notes: for jittered planes Δt depends on the worst element shapes, which
    get worse as the element count grows, but not on the element size: plane(20) vs
    plane(80) stays within a factor 2.5 (a size-dependent step, ∝ h or h², would differ by
    ≥ 4×).  The tighter factor 1.5 does not hold for every seed (seed 1: ≈ 2.0)."""
    a = _stable_dt(CrackMesh(*primitives.plane(20, rng=seed)))
    b = _stable_dt(CrackMesh(*primitives.plane(80, rng=seed)))
    assert 1 / 2.5 < a / b < 2.5
