"""Heuristic stress fields, curvature and fixed boundaries (Iben & O'Brien 2009, §4.2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import CrackMesh, SimParams, UniformShrinkage, primitives, simulate, validate
from sim.boundary import BelowHeight, boundary_vertices, fixed_mask
from sim.curvature import face_curvature, vertex_curvature_tensors
from sim.fields import (CurvatureBias, CurvatureScale, Directional, FourierNoise, Impact,
                        Masked, Noisy, Rings, curvature_measure, face_centroid_uv,
                        impact_weight)

HYP = settings(deadline=None, max_examples=25)


# ----------------------------------------------------------------------------- helpers
def world(mesh: CrackMesh, packed: np.ndarray) -> np.ndarray:
    """(M, 3, 3) world tensors E σ Eᵀ of packed in-frame stresses."""
    s = np.zeros((len(packed), 2, 2))
    s[:, 0, 0], s[:, 1, 1] = packed[:, 0], packed[:, 1]
    s[:, 0, 1] = s[:, 1, 0] = packed[:, 2]
    E = mesh.frames
    return np.einsum("mij,mjk,mlk->mil", E, s, E)


def frame_eig(packed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ascending eigenvalues (M, 2) and eigenvectors (M, 2, 2) of packed stresses."""
    s = np.stack([np.stack([packed[:, 0], packed[:, 2]], -1),
                  np.stack([packed[:, 2], packed[:, 1]], -1)], -2)
    return np.linalg.eigh(s)


def cylinder(radius=0.7, length=3.0, around=48, rows=40):
    """Open tube around the z axis, rows staggered by half a cell, outward normals."""
    th = 2 * np.pi * np.arange(around) / around
    z = np.linspace(0.0, length, rows + 1)
    ang = th[None, :] + (np.arange(rows + 1) % 2)[:, None] * np.pi / around
    pos = np.stack([radius * np.cos(ang), radius * np.sin(ang),
                    np.broadcast_to(z[:, None], ang.shape)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(rows), np.arange(around), indexing="ij")
    a = i * around + j
    b = i * around + (j + 1) % around
    c, d = a + around, b + around
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3),
                            np.stack([a, d, c], -1).reshape(-1, 3)])
    return pos, faces


@pytest.fixture(scope="module")
def plane_mesh():
    return CrackMesh(*primitives.plane(12, rng=3))


@pytest.fixture(scope="module")
def cyl():
    R, L = 0.7, 3.0
    mesh = CrackMesh(*cylinder(R, L))
    z = mesh.centroids()[:, 2]
    return mesh, R, (z > 0.3) & (z < L - 0.3)


RNG = np.random.default_rng(0)


# --------------------------------------------------------------------- Directional
@HYP
@given(st.floats(0, 2 * np.pi), st.floats(0.1, 5.0))
def test_directional_in_plane_gives_d_dT(plane_mesh, theta, mag):
    d = np.array([np.cos(theta), np.sin(theta), 0.0])
    s = Directional(tuple(3.7 * d), magnitude=mag).initial_stress(plane_mesh, RNG)
    np.testing.assert_allclose(world(plane_mesh, s), np.broadcast_to(mag * np.outer(d, d),
                               (plane_mesh.n_faces, 3, 3)), atol=1e-12)


def test_directional_along_normal_is_zero_and_rate(plane_mesh):
    s = Directional((0, 0, -2), magnitude=3.0).initial_stress(plane_mesh, RNG)
    np.testing.assert_allclose(s, 0.0, atol=1e-15)
    fld = Directional((1, 1, 1), magnitude=0.0, rate=2.0)
    assert fld.initial_stress(plane_mesh, RNG) is None
    r = fld.stress_rate(plane_mesh, RNG)
    # the out-of-plane part is dropped: |v|² = 2/3
    np.testing.assert_allclose(r[:, 0] + r[:, 1], 2.0 * 2.0 / 3.0)


def test_directional_validation():
    with pytest.raises(ValueError, match="direction"):
        Directional((0, 0, 0))
    with pytest.raises(ValueError, match="magnitude"):
        Directional((1, 0, 0), magnitude=-1.0)
    with pytest.raises(ValueError, match="parallel"):
        Directional.across_grain((0, 0, 1), (0, 0, 2))


vec3 = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@HYP
@given(vec3, vec3)
def test_across_grain_perpendicular_to_grain_and_normal(g, n):
    g, n = np.array(g), np.array(n)
    if np.linalg.norm(np.cross(g, n)) < 1e-3 * np.linalg.norm(g) * np.linalg.norm(n):
        return
    d = np.array(Directional.across_grain(g, n).direction)
    assert abs(np.linalg.norm(d) - 1) < 1e-12
    assert abs(d @ g) < 1e-9 * np.linalg.norm(g) and abs(d @ n) < 1e-9 * np.linalg.norm(n)


def test_across_grain_tension_is_across_the_grain(plane_mesh):
    s = Directional.across_grain((1, 0, 0), (0, 0, 1), 2.0).initial_stress(plane_mesh, RNG)
    W = world(plane_mesh, s)
    np.testing.assert_allclose(W[:, 1, 1], 2.0)  # tension along y …
    np.testing.assert_allclose(W[:, 0, 0], 0.0, atol=1e-12)  # … none along the grain x


# --------------------------------------------------------------------------- Rings
@HYP
@given(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(0.1, 3.0))
def test_rings_are_hoop_tensors(plane_mesh, cx, cy, mag):
    s = Rings((cx, cy, 5.0), (0, 0, 2), mag).initial_stress(plane_mesh, RNG)
    W = world(plane_mesh, s)
    r = plane_mesh.centroids() - np.array([cx, cy, 0.0])
    r /= np.linalg.norm(r, axis=1)[:, None]
    t = np.cross([0.0, 0.0, 1.0], r)
    np.testing.assert_allclose(np.einsum("mij,mj->mi", W, r), 0.0, atol=1e-12)  # ⟂ radial
    np.testing.assert_allclose(np.einsum("mij,mj->mi", W, t), mag * t, atol=1e-12)


def test_rings_no_stress_on_the_axis(plane_mesh):
    c = plane_mesh.centroids()[7]
    s = Rings(tuple(c), (0, 0, 1)).initial_stress(plane_mesh, RNG)
    assert np.all(s[7] == 0) and np.all(np.isfinite(s))
    assert np.count_nonzero(np.abs(s).sum(1) == 0) == 1


# -------------------------------------------------------------------------- Impact
def test_impact_weights():
    r = 0.8
    assert impact_weight(np.array([0.0]), r)[0] == 2.0
    assert impact_weight(np.array([0.0]), r, "paper")[0] == 2.0
    rim = np.array([r * (1 - 1e-9)])
    assert abs(impact_weight(rim, r)[0]) < 1e-8
    np.testing.assert_allclose(impact_weight(rim, r, "paper"), 2 * np.cos(1.0), rtol=1e-8)
    assert np.all(impact_weight(np.array([r, 2 * r]), r, "paper") == 0)


@HYP
@given(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(0.1, 0.6),
       st.sampled_from(["cosine", "paper"]))
def test_impact_radial_and_concentric(plane_mesh, px, py, radius, falloff):
    p = np.array([px, py, 0.0])
    s = Impact(tuple(p), radius, magnitude=1.5, falloff=falloff).initial_stress(plane_mesh, RNG)
    rel = plane_mesh.centroids() - p
    d = np.linalg.norm(rel, axis=1)
    out = d >= radius
    assert np.all(s[out] == 0)
    lam, vec = frame_eig(s[~out])
    w = impact_weight(d[~out], radius, falloff)
    np.testing.assert_allclose(lam[:, 0], 1.5 * w**2, atol=1e-12)  # radial: w² (Eq. 12)
    np.testing.assert_allclose(lam[:, 1], 1.5 * 1.5625 * w**2, atol=1e-12)  # 1.25² (Eq. 13)
    # the weaker eigenvector is radial
    radial = np.einsum("mki,mk->mi", plane_mesh.frames[~out], rel[~out]) / d[~out, None]
    big = w > 0.1
    np.testing.assert_allclose(np.abs(np.einsum("mi,mi->m", vec[big, :, 0], radial[big])), 1.0,
                               atol=1e-9)


def test_impact_centre_and_rim(plane_mesh):
    c = plane_mesh.centroids()
    p = c[0] + np.array([1e-4, 0, 0])
    R = 0.45
    d = np.linalg.norm(c - p, axis=1)
    near = np.argmin(d)
    lam, _ = frame_eig(Impact(tuple(p), R).initial_stress(plane_mesh, RNG))
    assert abs(lam[near, 0] - 4.0) < 1e-6  # w = 2 at the centre
    rim = (d > 0.9 * R) & (d < R)
    assert rim.any()
    assert lam[rim, 0].max() < (2 * np.cos(np.pi * 0.45)) ** 2 + 1e-12  # → 0 at the rim
    lam_p, _ = frame_eig(Impact(tuple(p), R, falloff="paper").initial_stress(plane_mesh, RNG))
    assert lam_p[rim, 0].min() > (2 * np.cos(1.0)) ** 2 - 1e-12  # jumps from 2cos(1)


def test_impact_validation():
    with pytest.raises(ValueError, match="radius"):
        Impact((0, 0, 0), 0.0)
    with pytest.raises(ValueError, match="falloff"):
        Impact((0, 0, 0), 1.0, falloff="linear")


# ----------------------------------------------------------------------- curvature
@pytest.mark.parametrize("R", [0.5, 3.0])
def test_sphere_curvature(R):
    mesh = CrackMesh(*primitives.icosphere(4, R))
    k1, k2, d1, d2 = face_curvature(mesh)
    assert abs(np.median(k1) * R - 1) < 0.05 and abs(np.median(k2) * R - 1) < 0.05
    assert np.all(k1 >= k2)
    n = mesh.normals()
    for d in (d1, d2):
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
        assert np.abs(np.einsum("mi,mi->m", d, n)).max() < 1e-12
    assert np.abs(np.einsum("mi,mi->m", d1, d2)).max() < 1e-12


def test_inward_sphere_is_negative():
    pos, faces = primitives.icosphere(3, 2.0)
    k1, k2, _, _ = face_curvature(CrackMesh(pos, faces[:, ::-1]))
    assert abs(np.median(k1) * 2.0 + 1) < 0.05 and abs(np.median(k2) * 2.0 + 1) < 0.05


def test_cylinder_curvature(cyl):
    mesh, R, inner = cyl
    k1, k2, d1, _ = face_curvature(mesh)
    assert abs(np.median(k1[inner]) * R - 1) < 0.05
    assert np.median(np.abs(k2[inner])) * R < 0.05
    assert np.median(np.abs(d1[inner, 2])) < 0.05  # d1 goes around, ⟂ the axis


def test_plane_curvature_is_zero():
    pos, faces = primitives.plane(10, rng=2)
    k1, k2, _, _ = face_curvature(CrackMesh(pos, faces))
    assert np.abs(k1).max() < 1e-9 and np.abs(k2).max() < 1e-9


def test_curvature_on_cracked_mesh():
    """Crack edges count as boundary edges: still finite, one value per current face."""
    mesh = CrackMesh(*primitives.icosphere(2))
    simulate(mesh, SimParams(max_events=10), [UniformShrinkage(2.0)], seed=1)
    assert mesh.n_crack_edges > 0
    k1, k2, d1, d2 = face_curvature(mesh)
    assert k1.shape == (mesh.n_faces,) and d2.shape == (mesh.n_faces, 3)
    assert np.all(np.isfinite(k1)) and np.all(np.isfinite(d1)) and np.all(k1 >= k2)


def test_curvature_rejects_non_manifold():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1.0]])
    faces = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    with pytest.raises(ValueError, match="manifold"):
        vertex_curvature_tensors(pos, faces)


def test_curvature_measures():
    k1, k2 = np.array([2.0]), np.array([-3.0])
    assert curvature_measure(k1, k2, "gaussian")[0] == 6.0
    assert curvature_measure(k1, k2, "mean")[0] == 0.5
    assert curvature_measure(k1, k2, "frobenius")[0] == pytest.approx(13**0.5)
    assert curvature_measure(k1, k2, "sum_squares")[0] == 13.0
    with pytest.raises(ValueError, match="measure"):
        CurvatureScale("max")
    with pytest.raises(ValueError, match="strength"):
        CurvatureScale(strength=1.5)


@pytest.mark.parametrize("measure,expect", [("gaussian", 0.25), ("mean", 0.5),
                                            ("frobenius", 2**0.5 / 2), ("sum_squares", 0.5)])
def test_curvature_measure_on_sphere(measure, expect):
    mesh = CrackMesh(*primitives.icosphere(3, 2.0))
    k1, k2, _, _ = face_curvature(mesh)
    assert np.median(curvature_measure(k1, k2, measure)) == pytest.approx(expect, rel=0.06)
    sc = CurvatureScale(measure).separation_scale(mesh, RNG)
    assert np.median(np.abs(sc - 1)) < 0.05  # uniform curvature: scale ≈ 1


@pytest.mark.parametrize("measure", ["gaussian", "mean", "frobenius", "sum_squares"])
def test_curvature_scale_plane_and_ellipsoid(plane_mesh, measure):
    assert np.all(CurvatureScale(measure).separation_scale(plane_mesh, RNG) == 1.0)
    pos, faces = primitives.icosphere(3)
    mesh = CrackMesh(pos * [1.0, 1.0, 0.4], faces)
    sc = CurvatureScale(measure).separation_scale(mesh, RNG)
    assert np.sum(sc * mesh.area) / mesh.area.sum() == pytest.approx(1.0)
    z = np.abs(mesh.centroids()[:, 2])
    assert np.median(sc[z < 0.05]) > 1.5 * np.median(sc[z > 0.35])  # rim ≫ poles
    assert np.all(sc >= 0)
    half = CurvatureScale(measure, 0.5).separation_scale(mesh, RNG)
    np.testing.assert_allclose(half, 0.5 + 0.5 * sc)


def test_curvature_bias_around_the_cylinder(cyl):
    mesh, R, inner = cyl
    s = CurvatureBias(scale=2.0).initial_stress(mesh, RNG)
    W = world(mesh, s)[inner]
    lam, vec = np.linalg.eigh(W)
    assert np.median(lam[:, 2]) * R == pytest.approx(2.0, rel=0.05)
    assert np.median(np.abs(vec[:, 2, 2])) < 0.05  # largest tension ⟂ axis: around
    assert np.median(np.abs(W[:, 2, 2])) * R < 0.1  # little along the axis
    assert CurvatureBias(1.0).stress_rate(mesh, RNG) is None
    np.testing.assert_allclose(CurvatureBias(0.0, rate=2.0).stress_rate(mesh, RNG), s)


# ----------------------------------------------------------------------- modifiers
def test_masked(plane_mesh):
    M = plane_mesh.n_faces
    base = UniformShrinkage(1.0, rate=0.5)
    assert np.all(Masked(base, np.zeros(M)).initial_stress(plane_mesh, RNG) == 0)
    w = np.linspace(0, 1, M)
    s = Masked(base, w).stress_rate(plane_mesh, RNG)
    np.testing.assert_allclose(s[:, 0], 0.5 * w)
    s = Masked(base, lambda m: np.full(m.n_faces, 0.25)).initial_stress(plane_mesh, RNG)
    np.testing.assert_allclose(s[:, :2], 0.25)
    with pytest.raises(ValueError, match=f"expected {M} values.*{M - 1}"):
        Masked(base, np.ones(M - 1)).initial_stress(plane_mesh, RNG)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        Masked(base, np.full(M, 1.5))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        Masked(base, lambda m: -np.ones(m.n_faces)).initial_stress(plane_mesh, RNG)
    sc = Masked(CurvatureScale(), np.zeros(M)).separation_scale(plane_mesh, RNG)
    assert np.all(sc == 1.0)  # passed through, not masked


def test_face_centroid_uv_follows_cracks():
    pos, faces = primitives.plane(10, rng=4)
    mesh = CrackMesh(pos, faces)
    uv = pos[faces][:, :, :2] * 2.0 + 0.5  # an affine planar UV map
    simulate(mesh, SimParams(max_events=15), [UniformShrinkage(1.5)], seed=2)
    assert mesh.n_faces > len(faces)
    np.testing.assert_allclose(face_centroid_uv(mesh, uv),
                               mesh.centroids()[:, :2] * 2.0 + 0.5, atol=1e-12)
    with pytest.raises(ValueError, match="param_uv"):
        face_centroid_uv(mesh, uv[:5])


def test_noisy_deterministic_per_seed(plane_mesh):
    fld = Noisy(UniformShrinkage(1.0, rate=1.0), 0.2, magnitude=0.3, angle_deg=10)
    a = fld.initial_stress(plane_mesh, np.random.default_rng(5))
    b = Noisy(UniformShrinkage(1.0), 0.2, 0.3, 10).initial_stress(plane_mesh,
                                                                  np.random.default_rng(5))
    c = fld.initial_stress(plane_mesh, np.random.default_rng(6))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.05
    rng = np.random.default_rng(7)  # one pass: initial and rate share the realisation
    np.testing.assert_array_equal(fld.initial_stress(plane_mesh, rng),
                                  fld.stress_rate(plane_mesh, rng))


def test_noisy_zero_is_identity(plane_mesh):
    base = UniformShrinkage(1.0, jitter=0.3)
    a = Noisy(base, 0.1, magnitude=0.0, angle_deg=0.0).initial_stress(
        plane_mesh, np.random.default_rng(3))
    np.testing.assert_array_equal(a, base.initial_stress(plane_mesh, np.random.default_rng(3)))


def test_noisy_rotation_keeps_eigenvalues(plane_mesh):
    base = Directional((1, 0, 0), 2.0)
    s = Noisy(base, 0.3, magnitude=0.0, angle_deg=30).initial_stress(plane_mesh, RNG)
    lam, vec = frame_eig(s)
    np.testing.assert_allclose(lam, np.broadcast_to([0.0, 2.0], lam.shape), atol=1e-12)
    d = np.einsum("mij,mj->mi", plane_mesh.frames, vec[:, :, 1])
    ang = np.degrees(np.arccos(np.clip(np.abs(d[:, 0]), 0, 1)))
    assert ang.max() > 5.0  # rotated …
    assert np.std(ang) > 1.0  # … by a varying angle


def test_noise_correlation_and_variance():
    pos, faces = primitives.plane(60, rng=1)
    mesh = CrackMesh(pos, faces)
    ell, mag = 0.05, 0.1
    c = mesh.centroids()
    rng = np.random.default_rng(0)
    i = rng.integers(0, len(c), 4000)
    j = rng.integers(0, len(c), 4000)
    dist = np.linalg.norm(c[i] - c[j], axis=1)
    # nearest other centroid of each i: ≈ 0.2 ℓ away
    dd = np.linalg.norm(c[i[:500], None] - c[None], axis=2)
    dd[np.arange(500), i[:500]] = np.inf
    nn = dd.argmin(1)
    assert np.median(dd[np.arange(500), nn]) < 0.25 * ell
    near, far, vals = [], [], []
    for seed in range(8):
        s = Noisy(UniformShrinkage(1.0), ell, magnitude=mag).initial_stress(
            mesh, np.random.default_rng(seed))
        n = (s[:, 0] - 1.0) / mag
        vals.append(n)
        near.append(np.stack([n[i[:500]], n[nn]]))
        far.append(np.stack([n[i[dist > 3 * ell]], n[j[dist > 3 * ell]]]))
    near, far = np.concatenate(near, 1), np.concatenate(far, 1)
    assert np.corrcoef(near)[0, 1] > 0.8
    assert abs(np.corrcoef(far)[0, 1]) < 0.3
    assert 0.7 < np.std(np.concatenate(vals)) < 1.3  # unit variance


def test_fourier_noise_kernel():
    nz = FourierNoise.draw(np.random.default_rng(1), 1.0, 256, 2)
    x = np.random.default_rng(2).uniform(-100, 100, (3000, 3))
    u = np.random.default_rng(3).standard_normal((3000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    a, b = nz(x), nz(x + 0.05 * u)
    assert np.corrcoef(a[0], b[0])[0, 1] > 0.95
    assert abs(np.corrcoef(a[0], nz(x + 3.5 * u)[0])[0, 1]) < 0.2
    assert abs(np.corrcoef(a[0], a[1])[0, 1]) < 0.2  # the two fields are independent
    np.testing.assert_allclose(a.std(axis=1), 1.0, atol=0.1)  # unit variance
    assert np.abs(a.mean(axis=1)).max() < 0.1  # zero mean


def test_modifier_validation():
    with pytest.raises(ValueError, match="correlation_length"):
        Noisy(UniformShrinkage(), 0.0)
    with pytest.raises(ValueError, match="field"):
        Masked(object(), np.ones(3))
    with pytest.raises(ValueError, match="magnitude"):
        Noisy(UniformShrinkage(), 1.0, magnitude=-0.1)


# ------------------------------------------------------------------------ boundary
def test_fixed_mask_on_plane():
    pos, faces = primitives.plane(4, rng=0)
    edge = (np.abs(pos[:, 0]) > 0.49) | (np.abs(pos[:, 1]) > 0.49)
    np.testing.assert_array_equal(boundary_vertices(faces), edge)
    np.testing.assert_array_equal(fixed_mask(pos, faces, "open"), edge)
    low = fixed_mask(pos, faces, BelowHeight(-0.4, axis=1))
    np.testing.assert_array_equal(low, pos[:, 1] < -0.49)
    assert low.sum() == 5
    m = fixed_mask(pos, faces, [0, 3, 7])
    assert m.sum() == 3 and m[[0, 3, 7]].all()
    with pytest.raises(ValueError, match=r"\[0, 25\)"):
        fixed_mask(pos, faces, [0, 25])
    with pytest.raises(ValueError, match="selector"):
        fixed_mask(pos, faces, "closed")
    with pytest.raises(ValueError, match="axis"):
        BelowHeight(0.0, axis=3)


def test_fixed_mask_on_cylinder():
    pos, faces = cylinder(0.5, 1.0, around=16, rows=6)
    rims = (pos[:, 2] < 1e-9) | (pos[:, 2] > 1 - 1e-9)
    np.testing.assert_array_equal(fixed_mask(pos, faces, "open"), rims)
    base = fixed_mask(pos, faces, BelowHeight(0.05))
    np.testing.assert_array_equal(base, pos[:, 2] < 1e-9)
    mesh = CrackMesh(pos, faces, fixed=base)
    np.testing.assert_array_equal(mesh.fixed, base)


# --------------------------------------------------------------------- integration
def _plane():
    return primitives.plane(16, rng=1)


def _sphere():
    return primitives.icosphere(2)


CASES = {
    "directional": (_plane, [Directional((1, 0, 0), 2.0)]),
    "across_grain": (_plane, [Directional.across_grain((0, 1, 0), (0, 0, 1), 2.0)]),
    "rings": (_plane, [Rings((0, 0, 0), (0, 0, 1), 2.0)]),
    "impact": (_plane, [Impact((0, 0, 0), 0.4), Impact((0.3, 0.3, 0), 0.2)]),
    "masked": (_plane, [Masked(UniformShrinkage(2.0), lambda m: (m.centroids()[:, 0] > 0)
                               .astype(float))]),
    "noisy": (_plane, [Noisy(UniformShrinkage(1.5, rate=0.5), 0.2, 0.3, 20)]),
    "curvature_bias": (_sphere, [CurvatureBias(2.0)]),
    "curvature_scale": (_sphere, [CurvatureScale("sum_squares"), UniformShrinkage(1.2)]),
}


@pytest.mark.parametrize("name", list(CASES))
def test_simulate_smoke(name):
    build, fields = CASES[name]
    mesh = CrackMesh(*build())
    res = simulate(mesh, SimParams(max_events=30), fields, seed=1)
    validate(mesh)
    assert res.n_events > 0


def test_simulate_noisy_is_reproducible():
    fields = CASES["noisy"][1]
    a = simulate(CrackMesh(*_plane()), SimParams(max_events=20), fields, seed=4)
    b = simulate(CrackMesh(*_plane()), SimParams(max_events=20), fields, seed=4)
    np.testing.assert_array_equal(a.crack_roots, b.crack_roots)
