"""The periodic simulation domain (sim.periodic): a flat torus with no boundary at all.

Topology (closed, Euler characteristic 0, every edge two faces, before and after
cracking), the minimum image (hypothesis), uniform tension in equilibrium at every node,
cracks that cross the tile's border and wrap around the torus, post-processing across
the border, and the pattern's statistics against the non-periodic simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from sim import (FIXED, FREE, CrackMesh, SimParams, Simulation, UniformShrinkage, finish_cracks,
                 network, periodic, post, validate)
from sim.isomesh import isotropic_mesh

HYP = settings(deadline=None, max_examples=60)
UNIT = (1.0, 1.0)
H = 0.03  # mud runs: ~1,300 vertices per unit tile, ~1 s each
SEEDS = range(8)
QUAD = (np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]]), np.array([[0, 1, 2], [0, 2, 3]]))


def undirected_edges(faces):
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def mud(per: bool, seed: int, h: float = H, period=UNIT):
    """A finished mud run (uniform shrinkage, jitter 0.05) on the torus or on the square
    with mirror edges (the non-periodic preset's boundary)."""
    if per:
        m = periodic.crack_mesh(periodic.periodic_mesh(period, h, seed=seed), period)
        params = SimParams()
    else:
        S = isotropic_mesh(*QUAD, h, seed=seed)
        m = CrackMesh(S.positions, S.faces)
        params = SimParams(open_boundary="symmetric")
    sim = Simulation(m, seed)
    sim.run(params, [UniformShrinkage(1.0, jitter=0.05)])
    finish_cracks(sim, params)
    return sim.result()


@pytest.fixture(scope="module")
def tiles():
    return [mud(True, s) for s in SEEDS]


@pytest.fixture(scope="module")
def squares():
    return [mud(False, s) for s in range(3)]


# ---------------------------------------------------------------- minimum image
periods = st.tuples(st.floats(0.1, 10.0), st.floats(0.1, 10.0))
coords = st.floats(-50.0, 50.0)


@HYP
@given(periods, st.lists(st.tuples(coords, coords, coords), min_size=1, max_size=8))
def test_min_image_is_the_shortest_equivalent_offset(L, ds):
    d = np.array(ds)
    r = periodic.min_image(d, L)
    Lv = np.array(L)
    assert np.all(np.abs(r[:, :2]) <= Lv / 2 + 1e-12 * (1 + np.abs(d[:, :2])))
    k = (d[:, :2] - r[:, :2]) / Lv  # whole periods removed
    assert_allclose(k, np.round(k), atol=1e-9)
    assert_array_equal(r[:, 2], d[:, 2])  # z is not periodic
    assert_array_equal(periodic.min_image(d, None), d)  # no-op without a period


@HYP
@given(periods, st.tuples(coords, coords), st.tuples(st.integers(-5, 5), st.integers(-5, 5)))
def test_wrap_lands_in_the_cell_and_forgets_whole_periods(L, p, k):
    Lv = np.array(L)
    w = periodic.wrap(np.array(p), L)
    assert np.all(w >= 0) and np.all(w < Lv)
    w2 = periodic.wrap(np.array(p) + np.array(k) * Lv, L)
    assert_allclose(periodic.min_image(w2 - w, L), 0.0, atol=1e-9)


@HYP
@given(periods, st.tuples(st.floats(0, 1), st.floats(0, 1)),
       st.tuples(st.floats(-1, 1), st.floats(-1, 1)), st.floats(0.0, 1.0))
def test_split_point_of_a_border_edge_lies_on_its_minimum_image(L, a01, off, t):
    """The wrap of a split point (what CrackMesh.split_edge does): in the cell, at t of
    the way along the short edge across the border."""
    Lv = np.array(L)
    a = np.array(a01) * Lv * (1 - 1e-9)
    b = periodic.wrap(a + np.array(off) * 0.2 * Lv, L)  # within a fifth of a period
    d = periodic.min_image(b - a, L)
    x = periodic.wrap(a + t * d, L)
    assert np.all(x >= 0) and np.all(x < Lv)
    assert_allclose(periodic.min_image(x - a, L), t * d, atol=1e-9 * Lv.max())
    assert_allclose(periodic.min_image(b - x, L), (1 - t) * d, atol=1e-9 * Lv.max())


_SMALL = {}


def small_tile():
    if "S" not in _SMALL:
        _SMALL["S"] = periodic.periodic_mesh((0.5, 0.4), 0.04, seed=5)
    return _SMALL["S"]


@settings(deadline=None, max_examples=25)
@given(st.integers(0, 10_000), st.floats(0.05, 0.95))
def test_split_of_an_edge_across_the_border_keeps_the_mesh_valid(pick, t):
    S = small_tile()
    L = (0.5, 0.4)
    m = periodic.crack_mesh(S, L)
    F = m.faces
    u, w = F.ravel(), np.roll(F, -1, axis=1).ravel()
    raw = np.abs(m.positions[w, :2] - m.positions[u, :2])
    crossing = np.nonzero((raw > np.array(L) / 2).any(axis=1))[0]
    assert crossing.size > 0
    i = crossing[pick % crossing.size]
    a, b = int(u[i]), int(w[i])
    d = m.offset(a, b)
    y = m.split_edge(a, b, t, int(i // 3))[0]
    assert np.all(m.positions[y, :2] >= 0) and np.all(m.positions[y, :2] < L)
    assert_allclose(m.offset(a, y), t * d, atol=1e-12)
    m.update_geometry()
    validate(m)
    assert_allclose(m.area.sum(), 0.5 * 0.4, rtol=1e-12)  # the split faces still tile the torus


# ---------------------------------------------------------------- the mesh
def test_periodic_mesh_is_a_closed_isotropic_torus():
    L, h = (1.0, 0.5), 0.025
    S = periodic.periodic_mesh(L, h, seed=3)
    V, F = S.positions.shape[0], S.faces
    e, counts = undirected_edges(F)
    assert np.all(counts == 2)  # every edge has two faces: no boundary at all
    assert V - e.shape[0] + F.shape[0] == 0  # Euler characteristic of the torus
    assert periodic.is_closed_torus(F, V)
    assert np.all(S.positions[:, :2] >= 0) and np.all(S.positions[:, :2] < L)
    c = periodic.unwrapped_face_corners(S.positions, F, L)
    cross = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    assert np.all(cross[:, 2] > 0)  # counter-clockwise seen from +z
    assert_allclose(0.5 * cross[:, 2].sum(), L[0] * L[1], rtol=1e-12)  # the faces tile the cell
    # exact parameterisation in the cell's two triangles, modulo the period
    Pp, Fp = periodic.cell_parameter_mesh(L)
    rec = np.einsum("mkj,mjd->mkd", S.corner_bary, Pp[Fp[S.face_param]])
    assert_allclose(periodic.min_image(rec - S.positions[F], L), 0.0, atol=1e-12)
    assert_allclose(S.corner_bary.sum(axis=2), 1.0, atol=1e-12)
    assert S.corner_bary.min() > -3 * h / min(L)  # faces across the border reach out a little
    d, lengths = network.segments(S.positions, e, L)
    assert 0.95 * h < lengths.mean() < 1.1 * h
    m = network.orientation_moments(network.planar_angles(d), lengths)
    assert max(m.values()) < 0.03  # no preferred edge direction
    ang = []
    for k in range(3):
        u, w = c[:, (k + 1) % 3] - c[:, k], c[:, (k + 2) % 3] - c[:, k]
        ang.append(np.degrees(np.arccos(np.einsum("ij,ij->i", u, w)
                                        / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1))))
    assert np.percentile(np.min(ang, axis=0), 1) > 20.0
    cm = periodic.crack_mesh(S, L)
    assert not np.any(cm.flags & (FREE | FIXED))
    validate(cm)


def test_edge_for_triangles_gives_the_triangle_count():
    for L, T in (((1.0, 1.0), 5000), ((2.0, 1.0), 3000), ((0.5, 0.8), 1200)):
        S = periodic.periodic_mesh(L, periodic.edge_for_triangles(L, T), seed=0)
        assert abs(S.faces.shape[0] - T) <= 2  # F = 2V on a torus, V rounded
    with pytest.raises(ValueError, match="triangles"):
        periodic.edge_for_triangles(UNIT, 3)


def test_periodic_mesh_is_deterministic_per_seed_and_refuses_coarse_edges():
    a, b = periodic.periodic_mesh(UNIT, 0.05, seed=1), periodic.periodic_mesh(UNIT, 0.05, seed=1)
    assert_array_equal(a.positions, b.positions)
    assert_array_equal(a.faces, b.faces)
    c = periodic.periodic_mesh(UNIT, 0.05, seed=2)
    assert not np.array_equal(a.positions, c.positions)
    with pytest.raises(ValueError, match="target_edge"):
        periodic.periodic_mesh(UNIT, 0.2)
    with pytest.raises(ValueError, match="period"):
        periodic.periodic_mesh((1.0, -1.0), 0.05)


def test_uniform_tension_is_c_at_every_node_on_the_torus():
    """§3.4 normalisation: v⁺ = c wherever a node has no boundary — on the torus, at
    every node; the same mesh density on a square has its boundary nodes below c."""
    c = 0.7
    m = periodic.crack_mesh(periodic.periodic_mesh((1.0, 0.6), 0.04, seed=4), (1.0, 0.6))
    m.stress[:, :2] = c
    _, lam = Simulation(m).separation()
    assert_allclose(lam, c, rtol=1e-9)
    S = isotropic_mesh(*QUAD, 0.04, seed=4)
    sq = CrackMesh(S.positions, S.faces)
    sq.stress[:, :2] = c
    _, lam_sq = Simulation(sq).separation()
    assert lam_sq.min() < 0.95 * c
    # and relaxing changes nothing: uniform tension on a torus is in equilibrium
    sim = Simulation(m)
    sim.relax(20, sim._dt(0.9), False)
    assert_allclose(m.stress[:, :2], c, rtol=1e-9)
    assert np.abs(m.displacement).max() < 1e-9


# ---------------------------------------------------------------- cracking
def test_valid_after_every_crack_event_and_the_root_mesh_stays_a_torus():
    L = (0.6, 0.5)
    m = periodic.crack_mesh(periodic.periodic_mesh(L, 0.035, seed=7), L)
    F0 = m.n_faces
    sim = Simulation(m, 7)
    n = [0]

    def check(_ev):
        validate(m)
        n[0] += 1

    params = SimParams()
    sim.run(params, [UniformShrinkage(1.0, jitter=0.05)], on_event=check)
    finish_cracks(sim, params)
    validate(m)
    assert n[0] > 30 and m.n_crack_edges > 50 and m.n_faces > F0
    assert not np.any(m.flags & (FREE | FIXED))  # cracks are the only boundary
    # identified by roots, the cracked mesh is still the closed torus it was cut from
    assert all(len(fl) == 2 for fl in m.edge_faces.values())
    n_roots = np.unique(m.root).size
    assert n_roots - len(m.edge_faces) + m.n_faces == 0
    assert_allclose(m.area.sum(), L[0] * L[1], rtol=1e-9)


def test_a_crack_wraps_around_the_torus_and_cells_count_its_loops():
    """Uniaxial tension σxx: cracks run along y, cross the border y = Ly → 0 and close
    on themselves around the torus (a closed chain whose unwrapped span is one period);
    the torus cut by k such parallel loops has k cells."""
    L = (1.0, 0.5)
    m = periodic.crack_mesh(periodic.periodic_mesh(L, 0.04, seed=2), L)
    ex = m.frames[:, 0, :]  # x components of each frame's e1, e2
    m.stress[:, 0], m.stress[:, 1] = ex[:, 0] ** 2, ex[:, 1] ** 2
    m.stress[:, 2] = ex[:, 0] * ex[:, 1]
    sim = Simulation(m, 0)
    sim.run(SimParams(toughness=0.9, max_cracks_per_round=1, max_events=40))
    validate(m)
    res = sim.result()
    pts, edges, vec = periodic.crack_graph(res)
    loops = 0
    for verts, es in network.chains(edges):
        if verts[0] != verts[-1]:
            continue
        span = network.chain_points(pts, verts, L)[-1] - pts[verts[0]]
        assert_allclose(np.abs(span[:2]), (0.0, L[1]), atol=1e-9)  # one turn around y
        loops += 1
    assert loops >= 1
    assert post.cells(res, return_count=True)[1] == loops
    # the loop crosses the border: an edge whose raw difference spans the cell
    crossing = np.abs(pts[edges[:, 1], 1] - pts[edges[:, 0], 1]) > L[1] / 2
    assert crossing.any()
    assert np.all(np.abs(vec[:, :2]).max(axis=1) < 3 * 0.04)  # and is short at its min image


def test_cracks_cross_the_border_without_ending_there(tiles):
    """No trace of the border in the crack graph: edges cross it in x and in y, crack
    ends are no more common near it than anywhere, and a crossing edge's ends go on."""
    band = 1.5 * H
    near_ends = all_ends = 0
    cross_x = cross_y = go_on = n_cross = 0
    for res in tiles:
        pts, edges, vec = periodic.crack_graph(res)
        raw = pts[edges[:, 1], :2] - pts[edges[:, 0], :2]
        cx, cy = np.abs(raw[:, 0]) > 0.5, np.abs(raw[:, 1]) > 0.5
        cross_x += int(cx.sum())
        cross_y += int(cy.sum())
        deg = network.degrees_of(edges, pts.shape[0])
        ce = edges[cx | cy]
        n_cross += ce.shape[0]
        go_on += int(((deg[ce[:, 0]] >= 2) & (deg[ce[:, 1]] >= 2)).sum())
        ends = np.nonzero(deg == 1)[0]
        all_ends += ends.size
        p = pts[ends, :2]
        near_ends += int(np.any((p < band) | (p > 1.0 - band), axis=1).sum())
        # at its minimum image every edge is mesh-short (the blue-noise Delaunay's longest
        # edges reach ~3.2 h), never a jump across the tile
        assert np.linalg.norm(vec, axis=1).max() < 4 * H
        assert_allclose(np.linalg.norm(vec, axis=1).sum(), res.crack_length(), rtol=1e-12)
    assert cross_x >= 10 and cross_y >= 10
    assert go_on >= 0.9 * n_cross
    band_share = 1.0 - (1.0 - 2 * band) ** 2
    assert near_ends <= 2.0 * band_share * max(all_ends, 1) + 2


# ---------------------------------------------------------------- post across the border
def test_post_processing_across_the_border(tiles):
    res = tiles[0]
    L = res.period
    gap = 0.5 * H
    wid = post.widen_to(res, gap, post.GapShape())
    op = post.crack_openings(res, wid.positions)
    assert_allclose(op.max(), gap, rtol=1e-9)  # a wrap error would open ~L
    # positions wrapped back into the cell measure the same openings (minimum image)
    assert_allclose(post.crack_openings(res, periodic.wrap(wid.positions, L)), op, atol=1e-12)
    # every face of the widened surface keeps its size (no face stretched across the cell)
    c = periodic.unwrapped_face_corners(wid.positions, res.faces, L)
    assert np.linalg.norm(c[:, 1:] - c[:, :1], axis=2).max() < 4 * H
    walls = post.side_walls(res, wid, 1.5, proportional=True)
    cw = periodic.unwrapped_face_corners(walls.positions, walls.faces, L)
    assert np.linalg.norm(cw[:, 1:] - cw[:, :1], axis=2).max() < 4 * H
    assert walls.depth.max() <= 1.5 * gap * (1 + 1e-9)
    cu = post.curl(res, wid, lift=0.5)
    assert_allclose(cu.positions[:, :2], wid.positions[:, :2], atol=1e-15)  # lifted along ±z only
    assert cu.height.max() > 0
    thin = post.thin_crack_data(res)
    d = thin.corner_distance[thin.crack_edge >= 0]
    assert d.max() < 3 * H
    assert np.all(thin.positions[res.positions.shape[0]:, :2] < L)  # split centroids wrapped
    ids, n = post.cells(res, return_count=True)
    assert n >= 3
    cen = periodic.face_centroids(res.positions, res.faces, L)
    fx = res.positions[res.faces][:, :, 0]
    raw = fx.max(axis=1) - fx.min(axis=1)
    across = np.unique(ids[raw > 0.5])  # cells holding a face across the x border
    assert across.size >= 1
    for i in across[:5]:  # one cell on both sides of the border, not two
        x = cen[ids == i, 0]
        assert x.min() < 2 * H and x.max() > L[0] - 2 * H


# ---------------------------------------------------------------- statistics
def _stats(res, margin):
    """(crack length per area, tortuosity, T-junction share, angles, lengths) — on the
    torus everywhere, on the square within ``margin`` of its edges left out."""
    pts, edges = network.crack_graph(res)
    per = res.period
    d, lengths = network.segments(pts, edges, per)
    mid = pts[edges[:, 0]] + 0.5 * periodic.min_image(pts[edges[:, 1]] - pts[edges[:, 0]], per)
    if per is None:
        inner = np.all((mid[:, :2] > margin) & (mid[:, :2] < 1 - margin), axis=1)
        area = (1 - 2 * margin) ** 2
    else:
        inner, area = np.ones(edges.shape[0], bool), 1.0
    deg = network.degrees_of(edges, pts.shape[0])
    jv = np.nonzero(deg == 3)[0]
    jin = np.ones(jv.size, bool) if per else np.all((pts[jv, :2] > margin)
                                                    & (pts[jv, :2] < 1 - margin), axis=1)
    ja = network.junction_angles(pts, edges, 3 * H, period=per)
    tort = network.tortuosity(pts, network.chains(edges), period=per)
    return (lengths[inner].sum() / area, tort, network.t_junction_share(ja[jin]),
            network.planar_angles(d[inner]), lengths[inner])


def test_periodic_mud_is_isotropic(tiles):
    """Orientation moments pooled over eight seeds: no trace of the tile's directions.

    The moments are those of the same cracks rotated at random (the null of
    ``network.isotropic_moments``), and the components along the tile's axes and
    diagonals (Re m2: x vs y; Re m4: axes vs diagonals) vanish.  At eight 1,300-vertex
    tiles the null itself reaches ~0.06; over 24 seeds m4 = 0.05 with Re m4 = +0.009,
    where the square's interior has Re m4 = +0.034 (its sides' direction)."""
    ang = np.concatenate([_stats(r, 0)[3] for r in tiles])
    lng = np.concatenate([_stats(r, 0)[4] for r in tiles])
    grp = np.concatenate([
        network.chain_index(r.crack_roots.shape[0], network.chains(network.crack_graph(r)[1]))
        + 10_000 * i for i, r in enumerate(tiles)])
    m = network.orientation_moments(ang, lng)
    null = network.isotropic_moments(ang, lng, np.unique(grp, return_inverse=True)[1], draws=400)
    for k in (2, 4, 6):
        assert m[k] <= 0.1, (k, m)
        assert m[k] <= np.quantile(null[k], 0.99), (k, m[k], np.quantile(null[k], 0.99))
    for k in (2, 4):  # signed: the tile's own directions
        assert abs(np.sum(lng * np.cos(k * ang)) / lng.sum()) <= 0.04, k


def test_periodic_mud_matches_the_square_inside(tiles, squares):
    """Statistically the same pattern as the non-periodic simulation away from its
    edges: crack density, tortuosity and T-junction share (loose bounds, few seeds)."""
    t = np.array([_stats(r, 0)[:3] for r in tiles]).mean(axis=0)
    s = np.array([_stats(r, 0.15)[:3] for r in squares]).mean(axis=0)
    assert 0.85 < t[0] / s[0] < 1.15, (t, s)
    assert t[1] < 1.1 and abs(t[1] - s[1]) < 0.06, (t, s)
    assert abs(t[2] - s[2]) < 0.15, (t, s)
    assert t[2] > 0.35  # sequential cracking: many T junctions (Goehring et al.)


# ---------------------------------------------------------------- fields on the torus
def test_noise_and_curvature_fields_see_no_border():
    """Noisy's Fourier features repeat with the tile; the normal-cycle curvature of the
    flat torus is zero at every face, those across the border included."""
    from sim import Noisy
    from sim.curvature import face_curvature
    from sim.fields.modifiers import FourierNoise

    L = (0.8, 0.6)
    nz = FourierNoise.draw(np.random.default_rng(3), 0.1, 64, 2).periodic(L)
    p = np.random.default_rng(4).random((50, 3))
    shifted = p + np.array([2 * L[0], -L[1], 0.0])
    assert_allclose(nz(shifted), nz(p), atol=1e-9)
    m = periodic.crack_mesh(periodic.periodic_mesh(L, 0.04, seed=1), L)
    k1, k2, _, _ = face_curvature(m)
    assert np.abs(k1).max() < 1e-9 and np.abs(k2).max() < 1e-9
    s = Noisy(UniformShrinkage(1.0), 0.1, magnitude=0.3).initial_stress(m, np.random.default_rng(0))
    # faces on both sides of the border see the same noise as their unwrapped neighbours:
    # the field has no jump between faces that share an edge across the border
    F = m.faces
    nb = np.array(sorted((min(f), max(f)) for f in m.edge_faces.values()))
    jump = np.abs(s[nb[:, 0], 0] - s[nb[:, 1], 0])
    c = periodic.unwrapped_face_corners(m.positions, F, L)
    raw = np.abs(m.positions[F][:, :, :2].max(axis=1) - m.positions[F][:, :, :2].min(axis=1))
    border = (raw > 0.5 * np.array(L)).any(axis=1)
    at = border[nb[:, 0]] | border[nb[:, 1]]
    assert at.sum() > 10 and jump[at].max() < 3 * np.percentile(jump[~at], 99) + 1e-12
    assert np.linalg.norm(c[:, 1:] - c[:, :1], axis=2).max() < 4 * 0.04
