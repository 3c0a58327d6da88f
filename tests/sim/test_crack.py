"""Crack insertion (Iben & O'Brien 2009, §4.3, Fig. 10): invariants, snapping, exactness."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim import CRACK, CrackMesh, CrackPolicy, primitives, validate
from sim import geometry
from sim.crack import crack_node

POLICY = CrackPolicy()


def hex_fan(rotate_deg: float = 0.0):
    """Vertex 0 at the origin inside a ring of 6 neighbours (at 0°, 60°, … + rotate),
    closed by an outer ring so every inner edge is interior."""
    ang = np.radians(np.arange(6) * 60.0 + rotate_deg)
    inner = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(6)])
    outer = 2.0 * np.column_stack([np.cos(ang + np.pi / 6), np.sin(ang + np.pi / 6), np.zeros(6)])
    pos = np.vstack([[0, 0, 0], inner, outer])
    faces = []
    for i in range(6):
        a, b = 1 + i, 1 + (i + 1) % 6
        o = 7 + i
        faces += [[0, a, b], [a, o, b]]
        faces += [[a, 7 + (i - 1) % 6, o]]
    return pos, np.array(faces)


def in_plane_normal(deg: float) -> np.ndarray:
    """Plane normal whose crack line runs at ``deg`` degrees from +x in z = 0."""
    t = math.radians(deg)
    return np.array([-math.sin(t), math.cos(t), 0.0])


def test_hex_fan_is_valid():
    pos, faces = hex_fan()
    m = CrackMesh(pos, faces)
    validate(m)
    assert not m.boundary_neighbours(0)


@pytest.mark.parametrize("phi, snapped", [(10.0, True), (14.0, True), (16.0, False), (30.0, False)])
def test_edge_snapping_threshold(phi, snapped):
    """Fig. 10 middle: a crack plane within θ₁ = 15° of an edge follows that edge."""
    pos, faces = hex_fan()
    m = CrackMesh(pos, faces)
    n0 = m.n_vertices
    out = crack_node(m, 0, in_plane_normal(phi), 0.1, 0.85, POLICY, 1, 0.0)
    assert out is not None and len(out.edges) == 2, "an interior node cracks both ways"
    validate(m)
    new_vertices = m.n_vertices - n0 - 1  # minus the duplicate of the cracked node
    if snapped:
        assert new_vertices == 0
        assert sorted(out.endpoints) == [1, 4]  # the vertices at 0° and 180°
    else:
        assert new_vertices == 2
    # the node is separated into two copies, both flagged as crack vertices
    copies = np.nonzero(m.root == 0)[0]
    assert copies.size == 2 and np.all(m.flags[copies] & CRACK)


def test_two_way_crack_directions_follow_plane():
    """The two new crack edges lie in the crack plane, on opposite sides of the node."""
    pos, faces = hex_fan()
    m = CrackMesh(pos, faces)
    n = in_plane_normal(37.0)
    out = crack_node(m, 0, n, 0.1, 0.85, POLICY, 1, 0.0)
    d = m.positions[out.endpoints] - m.positions[0]
    assert np.allclose(d @ n, 0.0, atol=1e-12)
    assert np.dot(d[0], d[1]) < 0


def test_crack_snapping_no_back_cracking():
    """Fig. 10 right: a second crack within θ₂ = 25° of an existing crack edge is not made;
    far from it the crack proceeds one way from the (now boundary) crack side."""
    pos, faces = hex_fan()
    m = CrackMesh(pos, faces)
    crack_node(m, 0, in_plane_normal(0.0), 0.1, 0.85, POLICY, 1, 0.0)  # along 0°–180°
    copies = np.nonzero(m.root == 0)[0]
    side = int(copies[0])
    before = (m.n_vertices, m.n_faces, m.n_crack_edges)
    assert crack_node(m, side, in_plane_normal(20.0), 0.1, 0.85, POLICY, 2, 0.0) is None
    assert (m.n_vertices, m.n_faces, m.n_crack_edges) == before, "a refused crack changes nothing"
    # perpendicular to the crack: one way only, into this side's half
    out = crack_node(m, side, in_plane_normal(90.0), 0.1, 0.85, POLICY, 2, 0.0)
    assert out is not None and len(out.edges) == 1
    validate(m)


def test_tip_continues_forward_and_gets_residual():
    """A crack tip cracks one way, ahead of the crack, and new tips receive α v* m(n̂) (Eq. 14)."""
    pos, faces = primitives.plane(8, jitter=0.0)
    m = CrackMesh(pos, faces)
    centre = int(np.argmin(np.linalg.norm(m.positions, axis=1)))
    n = in_plane_normal(3.0)
    out = crack_node(m, centre, n, 0.5, 0.8, POLICY, 1, 0.0)
    assert len(out.new_tips) == 2
    for tip in out.new_tips:
        assert m.is_tip(tip)
        np.testing.assert_allclose(m.residual[tip][:3], 0.8 * 0.5 * n**2, atol=1e-12)
    tip = out.new_tips[0]
    ahead = m.positions[tip] - m.positions[centre]
    out2 = crack_node(m, tip, n, 0.5, 0.8, POLICY, 2, 0.0)
    assert len(out2.edges) == 1
    step = m.positions[out2.endpoints[0]] - m.positions[tip]
    assert np.dot(step, ahead) > 0, "the tip cracked backwards"
    assert tip not in m.tips and not m.residual[tip].any()
    validate(m)


def test_crack_reaching_boundary_separates_it():
    """A crack that reaches an open boundary cuts the mesh there (two boundary copies)."""
    pos, faces = primitives.plane(4, jitter=0.0)
    m = CrackMesh(pos, faces)
    # vertex on the bottom edge, interior neighbour row above it: crack upward
    v = int(np.argmin(np.abs(m.positions[:, 0] - 0.0) + np.abs(m.positions[:, 1] + 0.5)))
    out = crack_node(m, v, in_plane_normal(90.0), 0.1, 0.85, POLICY, 1, 0.0)
    assert out is not None and len(out.edges) == 1, "a boundary node cracks one way"
    assert np.count_nonzero(m.root == v) == 2
    validate(m)


def test_cached_geometry_matches_recompute_after_cracks():
    """Derived per-face data is updated for every face a crack touched (no stale cache)."""
    pos, faces = primitives.plane(10, rng=3)
    m = CrackMesh(pos, faces)
    rng = np.random.default_rng(0)
    for k in range(15):
        v = int(rng.integers(m.n_vertices))
        crack_node(m, v, in_plane_normal(rng.uniform(0, 180)), 0.1, 0.85, POLICY, k + 1, 0.0)
    m.update_geometry()
    W = np.zeros_like(m.W)
    geometry.update_elements(m.positions, m.faces, np.arange(m.n_faces), m.frames.copy(), W,
                             m._cracked[: m.n_faces], m.beta_clamp, False)
    np.testing.assert_allclose(m.W, W, rtol=0, atol=1e-12)


def _random_mesh(kind: str, seed: int):
    if kind == "plane":
        return primitives.plane(6, jitter=0.3, rng=seed)
    if kind == "sphere":
        p, f = primitives.icosphere(2)
        r = np.random.default_rng(seed)
        return p * (1 + 0.05 * r.standard_normal((len(p), 1))), f
    p, f = primitives.plane(6, jitter=0.2, rng=seed)  # a bumpy sheet
    p[:, 2] = 0.2 * np.sin(3 * p[:, 0]) * np.cos(2 * p[:, 1])
    return p, f


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(["plane", "sphere", "bumpy"]), seed=st.integers(0, 10_000),
       n_cracks=st.integers(1, 25), data=st.data())
def test_invariants_hold_after_every_insertion(kind, seed, n_cracks, data):
    """Random meshes, random nodes, random plane normals: the mesh stays manifold and
    oriented, no sliver is made, and every corner's parameter location stays exact."""
    pos, faces = _random_mesh(kind, seed)
    m = CrackMesh(pos, faces)
    area0 = m.area.sum()
    for k in range(n_cracks):
        v = data.draw(st.integers(0, m.n_vertices - 1), label="node")
        n = np.array(data.draw(st.tuples(*[st.floats(-1, 1)] * 3), label="normal"))
        if np.linalg.norm(n) < 1e-3:
            continue
        n /= np.linalg.norm(n)
        crack_node(m, v, n, 0.2, 0.85, POLICY, k + 1, float(k))
        validate(m)
    m.update_geometry()
    # splitting never changes the covered area, and positions of old vertices never move
    assert m.area.sum() == pytest.approx(area0, rel=1e-12)
    np.testing.assert_array_equal(m.positions[: len(pos)], pos)
    # each crack edge's two sides are the same geometric segment
    sa, sb = m.crack_sides()
    P = m.positions
    if len(sa):
        np.testing.assert_allclose(P[sa], P[sb], atol=1e-15)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), phi=st.floats(0, 180))
def test_parameter_locations_exact_on_refined_parameter_mesh(seed, phi):
    """The parameter mesh may differ from the simulation mesh (the baker's refinement):
    every corner keeps barycentrics in its own parameter face through splits."""
    # simulation mesh = 1-to-4 refinement of a coarse plane; parameter mesh = the coarse one
    cp, cf = primitives.plane(3, jitter=0.2, rng=seed)
    pos, faces, fparam, bary = [], [], [], []
    for i, (a, b, c) in enumerate(cf):
        P = cp[[a, b, c]]
        B = np.eye(3)
        mids = [(0, 1), (1, 2), (2, 0)]
        Bm = [0.5 * (B[x] + B[y]) for x, y in mids]
        corners = [B[0], B[1], B[2], *Bm]  # 0,1,2, m01, m12, m20
        tri = [(0, 3, 5), (3, 1, 4), (5, 4, 2), (3, 4, 5)]
        base = len(pos)
        pos += [bb @ P for bb in corners]
        for t in tri:
            faces.append([base + t[0], base + t[1], base + t[2]])
            fparam.append(i)
            bary.append([corners[t[0]], corners[t[1]], corners[t[2]]])
    pos, faces = np.array(pos), np.array(faces)
    # weld the duplicated vertices so the refinement is one connected mesh
    _, inv = np.unique(np.round(pos, 12), axis=0, return_inverse=True)
    uniq = np.zeros((inv.max() + 1, 3))
    uniq[inv] = pos
    m = CrackMesh(uniq, inv[faces], face_param=np.array(fparam), corner_bary=np.array(bary),
                  param_positions=cp, param_faces=cf)
    validate(m)
    rng = np.random.default_rng(seed)
    for k in range(10):
        v = int(rng.integers(m.n_vertices))
        crack_node(m, v, in_plane_normal(phi + 17 * k), 0.1, 0.85, POLICY, k + 1, 0.0)
        validate(m)


@pytest.mark.parametrize("fraction, splits", [(0.2, False), (0.02, True)])
def test_split_pieces_respect_min_area(fraction, splits):
    """A crossing 5° off an edge (θ₁ disabled) cuts a ~10 % sliver: it is split when the
    pieces stay above min_area_fraction and snapped to the vertex otherwise."""
    pos, faces = hex_fan()
    m = CrackMesh(pos, faces)
    n0 = m.n_vertices
    policy = CrackPolicy(snap_edge_deg=0.5, snap_crack_deg=25.0, min_area_fraction=fraction)
    assert crack_node(m, 0, in_plane_normal(5.0), 0.1, 0.85, policy, 1, 0.0) is not None
    validate(m)
    assert (m.n_vertices - n0 - 1 > 0) == splits
    m.update_geometry()
    made = m._cracked[: m.n_faces]
    if splits:
        assert m.area[made].min() >= fraction * m.mean_input_area
