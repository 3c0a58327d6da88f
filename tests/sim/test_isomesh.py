"""Isotropic conforming simulation meshes (sim.isomesh): invariants and isotropy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from sim import CrackMesh, network, primitives
from sim.boundary import boundary_vertices
from sim.isomesh import isotropic_mesh

QUAD = (np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0.0]]),
        np.array([[0, 1, 2], [0, 2, 3]]))


def edges_of(faces):
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def check_invariants(P, F, S):
    """Every S face lies in its L face, positions come from the barycentric coordinates,
    S is an oriented manifold whose boundary is L's."""
    rep = np.einsum("mkj,mjd->mkd", S.corner_bary, P[F[S.face_param]])
    assert_allclose(rep, S.positions[S.faces], atol=1e-12)
    assert S.corner_bary.min() >= -1e-12
    assert_allclose(S.corner_bary.sum(axis=2), 1.0, atol=1e-12)
    CrackMesh(S.positions, S.faces, face_param=S.face_param, corner_bary=S.corner_bary,
              param_positions=P, param_faces=F)  # raises on non-manifold / misoriented
    nL = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])[S.face_param]
    p = S.positions[S.faces]
    nS = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(np.einsum("ij,ij->i", nS, nL) > 0)  # same orientation as the L face
    area_L = 0.5 * np.linalg.norm(np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]), axis=1)
    area_S = np.bincount(S.face_param, 0.5 * np.linalg.norm(nS, axis=1), minlength=F.shape[0])
    assert_allclose(area_S, area_L, rtol=1e-9)  # the S faces of each L face tile it
    # S's boundary vertices lie on L's boundary edges, and L's boundary vertices are S's
    bS = boundary_vertices(S.faces, S.positions.shape[0])
    bL = boundary_vertices(F, P.shape[0])
    assert set(np.nonzero(S.vertex_l >= 0)[0][bL[S.vertex_l[S.vertex_l >= 0]]]) <= set(np.nonzero(bS)[0])
    _, cL = edges_of(F)
    _, cS = edges_of(S.faces)
    assert (cS == 1).sum() >= (cL == 1).sum()


def test_plane_is_isotropic_with_edges_near_the_target():
    h = 0.01
    S = isotropic_mesh(*QUAD, h)
    check_invariants(*QUAD, S)
    e, _ = edges_of(S.faces)
    d, L = network.segments(S.positions, e)
    m = network.orientation_moments(network.planar_angles(d), L)
    assert max(m.values()) < 0.02  # a grid has m4 ≈ 0.2–1 (longest-edge bisection: 0.6)
    assert 0.95 * h < L.mean() < 1.1 * h
    want = 1.0 / (math.sqrt(3) / 4 * h * h)  # equilateral triangles of edge h
    assert 0.95 * want < S.faces.shape[0] < 1.05 * want


def test_triangles_are_well_shaped():
    S = isotropic_mesh(*QUAD, 0.02)
    p = S.positions[S.faces]
    ang = []
    for k in range(3):
        u, w = p[:, (k + 1) % 3] - p[:, k], p[:, (k + 2) % 3] - p[:, k]
        c = np.einsum("ij,ij->i", u, w) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
        ang.append(np.degrees(np.arccos(np.clip(c, -1, 1))))
    smallest = np.min(ang, axis=0)
    assert np.percentile(smallest, 1) > 20 and smallest.min() > 10


def test_shared_edges_conform_and_sphere_stays_closed():
    P, F = primitives.icosphere(2)
    S = isotropic_mesh(P, F, 0.08)
    check_invariants(P, F, S)
    _, c = edges_of(S.faces)
    assert np.all(c == 2)  # closed: every edge in two faces (conforming across L's edges)


def test_deterministic_and_seeded():
    a = isotropic_mesh(*QUAD, 0.05, seed=3)
    b = isotropic_mesh(*QUAD, 0.05, seed=3)
    c = isotropic_mesh(*QUAD, 0.05, seed=4)
    assert_array_equal(a.faces, b.faces)
    assert_array_equal(a.positions, b.positions)
    assert a.positions.shape != c.positions.shape or not np.array_equal(a.positions, c.positions)


def test_corner_xy_meshes_in_the_given_flattening():
    """The unrolled cylinder: meshed flat, rolled up exactly, closed along the seam."""
    pos, faces = primitives.isotropic_cylinder(0.04, radius=0.3, height=1.0)
    assert_allclose(np.hypot(pos[:, 0], pos[:, 1]), 0.3, atol=1e-12)
    CrackMesh(pos, faces)  # manifold and consistently oriented across the seam
    b = boundary_vertices(faces, pos.shape[0])
    assert set(np.round(pos[b, 2], 12)) == {0.0, 1.0}  # open only at the rims
    p = pos[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(np.einsum("ij,ij->i", n[:, :2], p.mean(axis=1)[:, :2]) > 0)  # outward


def test_one_l_face_smaller_than_the_target_stays_one_face():
    P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    S = isotropic_mesh(P, np.array([[0, 1, 2]]), 5.0)
    assert S.faces.shape == (1, 3)
    assert any(np.array_equal(np.roll(S.faces[0], k), [0, 1, 2]) for k in range(3))
    assert_array_equal(S.vertex_l, [0, 1, 2])


@pytest.mark.parametrize("bad, match", [
    (dict(target_edge=0.0), "target_edge"),
    (dict(target_edge=1e-6), "max_faces"),
    (dict(L_faces=np.array([[0, 1, 1]])), "non-degenerate"),
    (dict(L_faces=np.array([[0, 1, 7]])), "L_faces"),
    (dict(corner_xy=np.zeros((2, 3, 2))), "corner_xy"),
])
def test_bad_input_is_refused_with_a_clear_message(bad, match):
    kw = dict(L_positions=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]),
              L_faces=np.array([[0, 1, 2]]), target_edge=0.1)
    kw.update(bad)
    with pytest.raises(ValueError, match=match):
        isotropic_mesh(**kw)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.03, 0.3))
def test_random_surfaces_keep_every_invariant(seed, h):
    """Random bumpy grids (small and obtuse faces included) at random target lengths."""
    rng = np.random.default_rng(seed)
    P, F = primitives.plane(int(rng.integers(1, 6)), rng=seed)
    P[:, 2] = 0.2 * rng.standard_normal(P.shape[0])
    S = isotropic_mesh(P, F, h, seed=seed)
    check_invariants(P, F, S)


def test_large_meshes_are_numbered_along_rows_for_the_face_chunks():
    """From ROW_ORDER_FACES on, each L face's triangles are numbered along rows of
    ROW_BAND·h (not in qhull's order), so the simulation's face chunks are bands that
    share few nodes; smaller meshes keep their numbering (every preset's default tier)."""
    from sim import chunks
    from sim.isomesh import ROW_BAND, ROW_ORDER_FACES
    quad = (np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]]), np.array([[0, 1, 2], [0, 2, 3]]))
    h = math.sqrt(4.0 / (math.sqrt(3.0) * 1.2 * ROW_ORDER_FACES))
    S = isotropic_mesh(*quad, h)
    assert S.faces.shape[0] >= ROW_ORDER_FACES
    assert np.all(np.diff(S.face_param) >= 0)  # grouped by L face
    span = lambda m: np.median(np.ptp(m.faces, axis=1)) / m.positions.shape[0]  # noqa: E731
    assert span(S) < 1e-3  # a triangle's corners are close in memory
    shared = chunks.Chunks(CrackMesh(S.positions, S.faces)).shared_fraction
    assert shared < 0.05  # (random order within each face: most nodes are shared)
    assert span(isotropic_mesh(*quad, 4 * h)) > 1e-2  # small meshes: the tile's order
