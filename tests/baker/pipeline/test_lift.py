"""The simulation mesh S of a real output mesh L (sim.isomesh) and its lift onto the
input (baker.pipeline.lift).

Real meshes come from ../shared/meshes (see its README); tests that need them skip when
that folder is absent (a fresh clone).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from mesh_checks import edge_use, is_watertight_oriented, total_area

from baker.pipeline import lift as lift_mod
from baker.pipeline.lift import closest_point_on_triangles, closest_points, lift
from baker.pipeline.load import load_mesh
from baker.pipeline.simplify import simplify
from sim.invariants import validate
from sim.isomesh import isotropic_mesh
from sim.mesh import CrackMesh
from sim.primitives import icosphere


def check_sim_mesh(Lp, Lf, r):
    """Area kept, exact barycentrics, a valid cracking mesh on L, L's vertices kept."""
    assert r.faces.dtype == np.int64 and r.face_param.shape == (r.faces.shape[0],)
    assert total_area(r.positions, r.faces) == pytest.approx(total_area(Lp, Lf), rel=1e-12)
    np.testing.assert_allclose(r.corner_bary.sum(axis=2), 1.0, atol=1e-12)
    assert r.corner_bary.min() >= 0.0
    rec = np.einsum("mkj,mjd->mkd", r.corner_bary, Lp[Lf[r.face_param]])
    np.testing.assert_allclose(rec, r.positions[r.faces], atol=1e-9 * np.ptp(Lp, axis=0).max())
    mesh = CrackMesh(r.positions, r.faces, face_param=r.face_param, corner_bary=r.corner_bary,
                     param_positions=Lp, param_faces=Lf)
    validate(mesh)
    L_vertices = r.vertex_l >= 0
    np.testing.assert_array_equal(r.positions[L_vertices], Lp[r.vertex_l[L_vertices]])


def test_sim_mesh_of_a_box_is_conforming_and_watertight():
    box = trimesh.creation.box(extents=(1.0, 2.0, 0.5))
    Lp, Lf = np.asarray(box.vertices), np.asarray(box.faces)
    r = isotropic_mesh(Lp, Lf, 0.15)
    check_sim_mesh(Lp, Lf, r)
    assert is_watertight_oriented(r.faces)
    V, F = r.positions.shape[0], r.faces.shape[0]
    assert V - F // 2 * 3 + F == 2  # Euler characteristic of a sphere (E = 3F/2)
    assert F > 12 * 20


def test_sim_mesh_of_an_irregular_simplified_mesh(meshes):
    m = load_mesh(meshes / "teapot.stl")  # open: boundaries must subdivide conformingly
    Lp, Lf = simplify(m.positions, m.faces, target_faces=600)
    r = isotropic_mesh(Lp, Lf, 0.5 * np.median(np.linalg.norm(
        Lp[Lf[:, 1]] - Lp[Lf[:, 0]], axis=1)))
    check_sim_mesh(Lp, Lf, r)
    # open boundary: S's boundary edges are exactly L's boundary edges, subdivided
    _, cl = edge_use(Lf)
    _, cs = edge_use(r.faces)
    assert np.any(cl == 1) and np.any(cs == 1) and cs.max() <= 2


def test_lift_onto_the_dense_input():
    P, F = icosphere(4)  # dense input, 5120 faces
    Lp, Lf = icosphere(1)  # coarse output mesh, 80 faces, inside the sphere
    r = isotropic_mesh(Lp, Lf, 0.1)
    bary = r.corner_bary.copy()
    lifted = lift(r, P, F)
    np.testing.assert_array_equal(r.corner_bary, bary)  # parameterisation untouched
    assert lifted.shape == r.positions.shape
    radius = np.linalg.norm(lifted, axis=1)
    assert radius.max() <= 1 + 1e-12 and radius.min() > 0.98
    # independent check: brute force over every input face for a sample of vertices
    T = P[F]
    sample = np.random.default_rng(0).choice(lifted.shape[0], 40, replace=False)
    for i in sample:
        q = np.repeat(r.positions[i][None], T.shape[0], axis=0)
        cp = trimesh.triangles.closest_point(T, q)
        best = np.linalg.norm(cp - q, axis=1).min()  # (two faces can be equally close)
        assert abs(np.linalg.norm(lifted[i] - r.positions[i]) - best) <= 1e-12
        dist = np.linalg.norm(trimesh.triangles.closest_point(T, np.repeat(lifted[i][None],
                                                                           T.shape[0], 0))
                              - lifted[i], axis=1).min()
        assert dist <= 1e-9  # on the input surface
    mesh = CrackMesh(lifted, r.faces, face_param=r.face_param, corner_bary=r.corner_bary)
    validate(mesh)


def test_closest_point_kernel():
    a, b, c = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    cases = {(0.2, 0.3, 5.0): (0.2, 0.3, 0.0),  # interior
             (-1.0, -1.0, 0.0): (0.0, 0.0, 0.0),  # vertex a
             (3.0, -0.5, 1.0): (1.0, 0.0, 0.0),  # vertex b
             (0.5, -2.0, 0.0): (0.5, 0.0, 0.0),  # edge ab
             (1.0, 1.0, -1.0): (0.5, 0.5, 0.0),  # edge bc
             (-3.0, 0.5, 0.0): (0.0, 0.5, 0.0)}  # edge ca
    for q, want in cases.items():
        got = closest_point_on_triangles(np.array([q]), a, b, c)[0]
        np.testing.assert_allclose(got, want, atol=1e-15)
    rng = np.random.default_rng(3)
    t = rng.normal(size=(5000, 3, 3))
    p = 2 * rng.normal(size=(5000, 3))
    np.testing.assert_allclose(closest_point_on_triangles(p, t[:, 0], t[:, 1], t[:, 2]),
                               trimesh.triangles.closest_point(t, p), atol=1e-12)
    # the candidate search agrees with brute force on a mesh of very uneven faces
    box = trimesh.creation.box()
    r = isotropic_mesh(np.asarray(box.vertices), np.asarray(box.faces), 0.3)
    Vp = np.vstack([r.positions, box.vertices])
    Vf = np.vstack([r.faces[: r.faces.shape[0] // 2], box.faces + r.positions.shape[0]])
    q = rng.uniform(-1, 1, size=(300, 3))
    _, _, dist = closest_points(q, Vp, Vf)
    T = Vp[Vf]
    for i in range(0, 300, 10):
        all_cp = trimesh.triangles.closest_point(T, np.repeat(q[i][None], T.shape[0], 0))
        d = np.linalg.norm(all_cp - q[i], axis=1)
        assert dist[i] == pytest.approx(d.min(), abs=1e-12)
    assert lift_mod.LIFT_CHUNK > 0


def test_closest_points_among_long_slivers_agree_with_brute_force():
    """A CAD-like fan of 600 long slivers around a cylinder's cap and its thin side strips
    (cycloidal.ply's kind): every query, near or far, gets the brute-force distance, and
    a face that is that close."""
    k = 600
    a = 2 * np.pi * np.arange(k) / k
    rim = np.column_stack([np.cos(a), np.sin(a), np.zeros(k)])
    V = np.vstack([[[0.0, 0.0, 0.0]], rim, rim + [0, 0, 0.05]])
    i = np.arange(k)
    cap = np.column_stack([np.zeros(k, int), 1 + i, 1 + (i + 1) % k])
    side = np.vstack([np.column_stack([1 + i, 1 + k + i, 1 + (i + 1) % k]),
                      np.column_stack([1 + (i + 1) % k, 1 + k + i, 1 + k + (i + 1) % k])])
    F = np.vstack([cap, side])
    rng = np.random.default_rng(5)
    q = np.vstack([rng.uniform(-1.2, 1.2, (300, 3)) * [1, 1, 0.2],
                   rim[rng.integers(0, k, 100)] * rng.uniform(0.0, 1.0, (100, 1))
                   + rng.normal(scale=1e-3, size=(100, 3))])
    cp, face, dist = closest_points(q, V, F)
    T = V[F]
    for j in range(q.shape[0]):
        d = np.linalg.norm(trimesh.triangles.closest_point(T, np.repeat(q[j][None], len(T), 0))
                           - q[j], axis=1)
        assert dist[j] == pytest.approx(d.min(), abs=1e-12)
        assert d[face[j]] == pytest.approx(d.min(), abs=1e-12)
        assert np.linalg.norm(cp[j] - q[j]) == pytest.approx(dist[j], abs=1e-12)
