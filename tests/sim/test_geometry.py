"""Per-element geometry (sim.geometry, sim.mesh): frames, areas, β of Eq. 2, F of Eq. 7,
and the β conditioning of §4.3 (singular-value clamp of G = β[:, :2])."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from sim import CrackMesh, primitives
from sim import geometry
from sim.geometry import _clamp_singular_values, singular_values

SETTINGS = dict(max_examples=40, deadline=None)

coord = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
triangle = st.lists(coord, min_size=9, max_size=9).map(lambda v: np.array(v).reshape(3, 3))


def _quality(p: np.ndarray) -> float:
    """2·area / (longest edge)²: 0 for degenerate, √3/2 for equilateral."""
    n = np.cross(p[1] - p[0], p[2] - p[0])
    e = max(np.sum((p[(k + 1) % 3] - p[k]) ** 2) for k in range(3))
    return float(np.linalg.norm(n) / e) if e > 0 else 0.0


def _one_triangle_mesh(p: np.ndarray) -> CrackMesh:
    return CrackMesh(p, np.array([[0, 1, 2]]))


def _eq2_beta(m: np.ndarray) -> np.ndarray:
    """β of Eq. 2 from local 2-D node coordinates m (3, 2): inverse of [[m1 m2 m3],[1 1 1]]."""
    return np.linalg.inv(np.vstack([m.T, np.ones(3)]))


def test_right_triangle_beta_area_frame():
    """§3.3 Eq. 2 on the right triangle (0,0,0), (2,0,0), (0,1,0): frame e1 = x̂ (along
    p2−p1), e2 = ŷ; β[:, :2] = rows ∇φ_j = (−½, −1), (½, 0), (0, 1); area 1; F = E (Eq. 7)."""
    p = np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0]])
    mesh = _one_triangle_mesh(p)
    E = mesh.frames[0]
    assert_allclose(E, [[1, 0], [0, 1], [0, 0]], atol=1e-15)
    G_expected = np.array([[-0.5, -1.0], [0.5, 0.0], [0.0, 1.0]])
    assert_allclose(mesh.G[0], G_expected, atol=1e-15)
    # same thing through the literal inverse of Eq. 2 (m1 = (0,0), m2 = (2,0), m3 = (0,1))
    beta = _eq2_beta(np.array([[0.0, 0], [2, 0], [0, 1]]))
    assert_allclose(mesh.G[0], beta[:, :2], atol=1e-15)
    assert_allclose(beta[:, 2], [1, 0, 0], atol=1e-15)
    assert_allclose(mesh.area[0], 1.0, rtol=1e-15)
    assert_allclose(mesh.F[0], E, atol=1e-15)
    # packed layout: G[j, k] at column 2j + k, F[r, k] at 6 + 2r + k, area at 12
    assert_array_equal(mesh.W[0, 0:6], G_expected.ravel())
    assert_array_equal(mesh.W[0, 6:12], mesh.F[0].ravel())
    assert mesh.W[0, 12] == mesh.area[0]


@settings(**SETTINGS)
@given(triangle)
def test_random_triangle_element_geometry(p):
    """§3.3 / Eq. 2 / Eq. 7 for arbitrary non-degenerate triangles in any 3-D orientation:
    frame orthonormal, e1 ∥ p2−p1, e1×e2 = unit normal; area = ½|(p2−p1)×(p3−p1)|;
    G = β[:, :2] is the inverse of Eq. 2's matrix; Σ_j G_j = 0; Σ_j m_j G_j = I₂ (β maps
    local coordinates to barycentric ones); F = Σ_j p_j G_jᵀ = E for unclamped faces."""
    assume(_quality(p) > 0.05)
    mesh = _one_triangle_mesh(p)
    E, G, F = mesh.frames[0], mesh.G[0], mesh.F[0]
    L = np.max(np.abs(p - p.mean(0)))  # length scale
    assert_allclose(E.T @ E, np.eye(2), atol=1e-12)
    a = p[1] - p[0]
    assert_allclose(E[:, 0], a / np.linalg.norm(a), atol=1e-12)
    n = np.cross(a, p[2] - p[0])
    assert_allclose(np.cross(E[:, 0], E[:, 1]), n / np.linalg.norm(n), atol=1e-12)
    assert_allclose(mesh.area[0], 0.5 * np.linalg.norm(n), rtol=1e-12)

    m = (p - p[0]) @ E  # local 2-D coordinates m_j = Eᵀ (p_j − p_1)
    assert_allclose(m[:, :], (p - p[0]) @ E)
    beta = _eq2_beta(m)
    assert_allclose(G * L, beta[:, :2] * L, atol=1e-9)
    assert_allclose(G.sum(axis=0) * L, 0.0, atol=1e-12)
    assert_allclose(m.T @ G, np.eye(2), atol=1e-9)  # Σ_j m_j G_j = I₂
    # barycentric identity at a random interior point: β [x; 1] = barycentric coordinates
    w = np.array([0.2, 0.3, 0.5])
    x = w @ m
    assert_allclose(beta @ np.append(x, 1.0), w, atol=1e-9)
    assert_allclose(F, E, atol=1e-9)
    assert_allclose(F, p.T @ G, atol=1e-9)  # Eq. 7 with world positions (not offsets)


@pytest.mark.parametrize("kind", ["plane", "sphere"])
def test_mesh_geometry_all_faces(kind):
    """Eq. 2 / Eq. 7 over whole meshes: Σ_j G_j = 0, F = E (no input face is clamped,
    §4.3), areas equal ½|cross|, frames orthonormal with e1 along p2−p1 and e1×e2 the
    oriented face normal; on the sphere the normals point outward (consistent CCW faces)."""
    pos, faces = primitives.plane(10, rng=3) if kind == "plane" else primitives.icosphere(2)
    mesh = CrackMesh(pos, faces)
    p = pos[faces]
    E = mesh.frames
    assert_allclose(mesh.G.sum(axis=1), 0.0, atol=1e-10)
    assert_allclose(mesh.F, E, atol=1e-12)
    assert_allclose(mesh.F, np.einsum("fjr,fjk->frk", p, mesh.G), atol=1e-12)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert_allclose(mesh.area, 0.5 * np.linalg.norm(n, axis=1), rtol=1e-12)
    assert_allclose(np.einsum("fri,frj->fij", E, E), np.broadcast_to(np.eye(2), (len(faces), 2, 2)),
                    atol=1e-12)
    a = p[:, 1] - p[:, 0]
    assert_allclose(E[:, :, 0], a / np.linalg.norm(a, axis=1, keepdims=True), atol=1e-12)
    assert_allclose(mesh.normals(), n / np.linalg.norm(n, axis=1, keepdims=True), atol=1e-12)
    if kind == "sphere":
        assert np.all(np.einsum("fr,fr->f", mesh.normals(), mesh.centroids()) > 0)
    else:
        assert_allclose(mesh.normals(), np.broadcast_to([0, 0, 1.0], (len(faces), 3)), atol=1e-12)


@pytest.mark.parametrize("s", [1e-3, 7.0, 1e3])
def test_beta_units_scale_as_inverse_length(s):
    """Eq. 2: β[:, :2] has units 1/length, area length², F (Eq. 7) is dimensionless.
    Scaling the mesh by s gives G/s, s²A and the same F and frames."""
    pos, faces = primitives.plane(6, rng=2)
    a, b = CrackMesh(pos, faces), CrackMesh(pos * s, faces)
    assert_allclose(b.G * s, a.G, rtol=1e-9, atol=1e-9 * np.abs(a.G).max())
    assert_allclose(b.area, a.area * s * s, rtol=1e-9)
    assert_allclose(b.F, a.F, atol=1e-12)
    assert_allclose(b.frames, a.frames, atol=1e-12)
    assert_allclose(b.beta_clamp * s, a.beta_clamp, rtol=1e-9)


# ------------------------------------------------------------------ β conditioning (§4.3)

def _random_G(rng: np.random.Generator, cond: float, scale: float) -> np.ndarray:
    """A 3×2 matrix with zero column sums (rows sum to zero) and given condition number."""
    # orthonormal basis of the plane ⟂ (1,1,1), then random rotation inside it
    Q = np.linalg.qr(np.column_stack([np.ones(3), rng.standard_normal((3, 2))]))[0][:, 1:]
    V = np.linalg.qr(rng.standard_normal((2, 2)))[0]
    R = np.linalg.qr(rng.standard_normal((2, 2)))[0]
    return scale * Q @ R @ np.diag([1.0, 1.0 / cond]) @ V.T


@settings(**SETTINGS)
@given(seed=st.integers(0, 2**32 - 1), cond=st.floats(1.0, 1e3),
       scale=st.floats(1e-3, 1e3), thr_frac=st.floats(0.01, 1.5))
def test_clamp_singular_values(seed, cond, scale, thr_frac):
    """§4.3 β conditioning as implemented: G = U S Vᵀ → U min(S, thr) Vᵀ.  Singular values
    become min(s, thr), left/right singular vectors are kept (so Σ_j G_j = 0 survives:
    the columns of U are ⟂ (1,1,1)), and G is untouched when s_max ≤ thr."""
    rng = np.random.default_rng(seed)
    G0 = _random_G(rng, cond, scale)
    U, S, Vt = np.linalg.svd(G0, full_matrices=False)
    thr = thr_frac * S[0]
    G = G0.copy()
    _clamp_singular_values(G, thr)
    expected = U @ np.diag(np.minimum(S, thr)) @ Vt
    assert_allclose(G, expected, atol=1e-10 * S[0])
    assert_allclose(singular_values(G), np.minimum(S, thr), rtol=1e-8, atol=1e-12 * S[0])
    assert_allclose(G.sum(axis=0), 0.0, atol=1e-12 * S[0])
    # left singular vectors preserved: G V = U diag(min(s, thr))
    assert_allclose(G @ Vt.T, U * np.minimum(S, thr), atol=1e-10 * S[0])
    if thr >= S[0] * (1 + 1e-9):
        assert_array_equal(G, G0)


def test_clamp_exact_cases():
    """§4.3 clamp on hand-made G: diag-like G with singular values (4, 1) and thr 2 → (2, 1);
    thr 0.5 → (0.5, 0.5) i.e. G scaled by the per-direction factors."""
    # columns orthogonal to (1,1,1): u1 = (1,-1,0)/√2, u2 = (1,1,-2)/√6
    u1 = np.array([1.0, -1, 0]) / np.sqrt(2)
    u2 = np.array([1.0, 1, -2]) / np.sqrt(6)
    G = np.column_stack([4 * u1, 1 * u2])
    g = G.copy()
    _clamp_singular_values(g, 2.0)
    assert_allclose(g, np.column_stack([2 * u1, u2]), atol=1e-14)
    g = G.copy()
    _clamp_singular_values(g, 0.5)
    assert_allclose(g, np.column_stack([0.5 * u1, 0.5 * u2]), atol=1e-14)


def test_update_elements_clamps_only_masked_faces():
    """§4.3: only faces flagged for conditioning are clamped; a clamped sliver's G has
    singular values ≤ thr, keeps Σ_j G_j = 0, F stays Σ_j p_j G_jᵀ (Eq. 7 with the
    conditioned β) and the area is the true area."""
    pos = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 0.01, 0], [0, 1, 0]])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    E = np.zeros((2, 3, 2))
    W = np.zeros((2, geometry.W_COLS))
    idx = np.arange(2, dtype=np.int64)
    geometry.update_elements(pos, faces, idx, E, W, np.zeros(2, bool), 0.0, True)
    G_free = W[:, :6].reshape(2, 3, 2).copy()
    thr = 2.5
    assert singular_values(G_free[0])[0] > thr and singular_values(G_free[1])[0] > thr
    geometry.update_elements(pos, faces, idx, E, W, np.array([True, False]), thr, False)
    G = W[:, :6].reshape(2, 3, 2)
    F = W[:, 6:12].reshape(2, 3, 2)
    assert singular_values(G[0])[0] <= thr * (1 + 1e-12)
    assert_allclose(G[0].sum(axis=0), 0.0, atol=1e-12)
    assert_array_equal(G[1], G_free[1])  # not masked → untouched
    assert_allclose(F[0], pos[faces[0]].T @ G[0], atol=1e-12)
    assert_allclose(F[1], E[1], atol=1e-12)
    assert_allclose(W[:, 12], geometry.triangle_areas(pos, faces), rtol=1e-12)


@settings(**SETTINGS)
@given(triangle, st.floats(0.0, 2 * np.pi), st.booleans())
def test_inherited_frame_is_equivalent(p, theta, flip_normal):
    """sim.geometry design note (§3.3 frame choice): any orthonormal in-plane frame gives
    the same physics, so faces made by splits keep their parent's frame.  Recomputing G
    with a frame E' = E Q (Q an in-plane rotation, or a reflection that flips e1×e2) via
    update_elements(init_frame=False) gives G' = G Q, F' = E' (Eq. 7), the same area, and
    Eq. 1 forces unchanged when the stress is expressed in the new frame (σ' = Qᵀ σ Q)."""
    assume(_quality(p) > 0.05)
    faces = np.array([[0, 1, 2]])
    E = np.zeros((1, 3, 2))
    W = np.zeros((1, geometry.W_COLS))
    idx = np.zeros(1, np.int64)
    no_clamp = np.zeros(1, bool)
    geometry.update_elements(p, faces, idx, E, W, no_clamp, 0.0, True)
    G = W[0, :6].reshape(3, 2).copy()
    c, s = np.cos(theta), np.sin(theta)
    Q = np.array([[c, -s], [s, c]])
    if flip_normal:
        Q = Q @ np.diag([1.0, -1.0])
    E2 = (E[0] @ Q)[None].copy()
    W2 = np.zeros_like(W)
    geometry.update_elements(p, faces, idx, E2, W2, no_clamp, 0.0, False)
    assert_array_equal(E2[0], E[0] @ Q)  # frame kept, not recomputed
    G2 = W2[0, :6].reshape(3, 2)
    F2 = W2[0, 6:12].reshape(3, 2)
    L = np.max(np.abs(p - p.mean(0)))
    assert_allclose(G2 * L, G @ Q * L, atol=1e-9)
    assert_allclose(F2, E2[0], atol=1e-9)
    assert_allclose(W2[0, 12], W[0, 12], rtol=1e-12)
    sig = np.array([[1.3, -0.4], [-0.4, 0.7]])
    f1 = -W[0, 12] * E[0] @ sig @ G.T
    f2 = -W2[0, 12] * F2 @ (Q.T @ sig @ Q) @ G2.T
    assert_allclose(f2, f1, atol=1e-9 * np.abs(f1).max())
