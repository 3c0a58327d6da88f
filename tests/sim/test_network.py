"""Crack-network statistics (sim.network) on hand-built graphs with known answers."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import network as nw


def grid_graph(n=5):
    """An n×n grid of unit segments along x and y."""
    pts = np.array([(i, j) for j in range(n) for i in range(n)], float)
    idx = lambda i, j: j * n + i
    edges = [(idx(i, j), idx(i + 1, j)) for j in range(n) for i in range(n - 1)]
    edges += [(idx(i, j), idx(i, j + 1)) for j in range(n - 1) for i in range(n)]
    return pts, np.array(edges)


def test_square_grid_has_full_fourfold_moment_and_no_twofold():
    pts, edges = grid_graph()
    d, L = nw.segments(pts, edges)
    m = nw.orientation_moments(nw.planar_angles(d), L)
    assert abs(m[4] - 1.0) < 1e-12
    assert m[2] < 1e-12
    assert m[6] < 1e-12  # 6·90° = 540°: x and y segments cancel


def test_parallel_lines_have_unit_moments_and_rotation_invariance():
    th = np.deg2rad(37.0)
    pts = np.array([[0, 0], [np.cos(th), np.sin(th)], [0, 1], [np.cos(th), 1 + np.sin(th)]])
    edges = np.array([[0, 1], [2, 3]])
    d, L = nw.segments(pts, edges)
    m = nw.orientation_moments(nw.planar_angles(d), L)
    assert all(abs(m[k] - 1.0) < 1e-12 for k in (2, 4, 6))


def test_isotropic_null_of_many_random_chains_is_small():
    pts, edges = grid_graph(12)  # strongly 4-fold (m4 = 1) ...
    d, L = nw.segments(pts, edges)
    groups = np.arange(edges.shape[0])  # ... but every segment rotated on its own
    null = nw.isotropic_moments(nw.planar_angles(d), L, groups, draws=50, seed=1)
    # E = 264 unit segments: E|m| ≈ sqrt(π / (4E)) ≈ 0.055
    assert 0.02 < np.median(null[4]) < 0.09


def test_chains_cover_every_edge_once_and_split_at_junctions():
    pts, edges = grid_graph(3)
    ch = nw.chains(edges)
    idx = nw.chain_index(edges.shape[0], ch)
    assert (idx >= 0).all()
    covered = np.concatenate([es for _, es in ch])
    assert sorted(covered.tolist()) == list(range(edges.shape[0]))
    deg = nw.degrees_of(edges, pts.shape[0])
    for verts, _ in ch:  # inner vertices have degree 2, ends do not
        assert all(deg[v] == 2 for v in verts[1:-1])
        assert deg[verts[0]] != 2 and deg[verts[-1]] != 2


@given(st.lists(st.tuples(st.integers(0, 15), st.integers(0, 15)), min_size=1, max_size=60))
@settings(max_examples=60, deadline=None)
def test_chains_partition_any_graph(pairs):
    edges = np.array([(a, b) for a, b in pairs if a != b] or [(0, 1)], np.int64)
    ch = nw.chains(edges)
    covered = np.concatenate([es for _, es in ch])
    assert sorted(covered.tolist()) == list(range(edges.shape[0]))
    for verts, es in ch:
        assert len(verts) == len(es) + 1
        for (a, b), e in zip(zip(verts[:-1], verts[1:]), es):
            assert {a, b} == set(edges[e].tolist())


def test_closed_loop_is_one_chain():
    n = 12
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = np.column_stack([np.cos(t), np.sin(t)])
    edges = np.column_stack([np.arange(n), (np.arange(n) + 1) % n])
    ch = nw.chains(edges)
    assert len(ch) == 1 and ch[0][0][0] == ch[0][0][-1]
    assert np.isnan(nw.tortuosity(pts, ch))  # no open chain
    # a regular n-gon turns by 2π/n at each of its n − 1 inner vertices
    perim = n * 2 * np.sin(np.pi / n)
    assert abs(nw.turning_rate(pts, ch) - (n - 1) * 2 * np.pi / n / perim) < 1e-9


def test_straight_crack_has_tortuosity_one_and_zigzag_known_values():
    straight = np.column_stack([np.arange(6.0), np.zeros(6)])
    e = np.column_stack([np.arange(5), np.arange(1, 6)])
    ch = nw.chains(e)
    assert abs(nw.tortuosity(straight, ch) - 1.0) < 1e-12
    assert nw.turning_rate(straight, ch) == 0.0
    # zig-zag at ±45°: path/chord = √2, a 90° turn at each of the 3 inner vertices
    zig = np.column_stack([np.arange(5.0), np.array([0, 1, 0, 1, 0.0])])
    ch = nw.chains(e[:4])
    assert abs(nw.tortuosity(zig, ch) - np.sqrt(2)) < 1e-12
    assert abs(nw.turning_rate(zig, ch) - 3 * (np.pi / 2) / (4 * np.sqrt(2))) < 1e-12


def test_t_and_y_junctions():
    # T: branches to +x, −x (a straight crack) and +y (the later crack meeting it)
    pts = np.array([[0, 0], [1, 0], [2, 0], [-1, 0], [-2, 0], [0, 1], [0, 2.0]])
    edges = np.array([[0, 1], [1, 2], [0, 3], [3, 4], [0, 5], [5, 6]])
    a = nw.junction_angles(pts, edges, reach=1.5)
    assert a.shape == (1, 3)
    np.testing.assert_allclose(a[0], [180, 90, 90], atol=1e-9)
    assert nw.t_junction_share(a) == 1.0
    # Y: three branches 120° apart
    t = np.deg2rad([90, 210, 330])
    pts = np.vstack([[0, 0], np.column_stack([np.cos(t), np.sin(t)])])
    edges = np.array([[0, 1], [0, 2], [0, 3]])
    a = nw.junction_angles(pts, edges, reach=0.5)
    np.testing.assert_allclose(a[0], [120, 120, 120], atol=1e-9)
    assert nw.t_junction_share(a) == 0.0
    assert np.isnan(nw.t_junction_share(np.zeros((0, 3))))


def test_branch_direction_reaches_past_the_first_zigzag():
    # the +y branch starts with a kink to the side but runs straight up beyond it
    pts = np.array([[0, 0], [1, 0], [-1, 0], [0.3, 0.3], [0, 3.0]])
    edges = np.array([[0, 1], [0, 2], [0, 3], [3, 4]])
    near = nw.junction_angles(pts, edges, reach=0.1)[0]
    far = nw.junction_angles(pts, edges, reach=2.0)[0]
    assert abs(far[1] - 90) < 6 and abs(near[1] - 90) > 30


def test_length_share_within_reference():
    pts = np.array([[0, 0], [1, 0], [0, 0], [0, 3.0]])
    edges = np.array([[0, 1], [2, 3]])
    d, L = nw.segments(pts, edges)
    d3 = np.column_stack([d, np.zeros(2)])
    assert nw.length_share_within(d3, L, np.array([0, 1.0, 0]), 20) == 0.75
    assert nw.length_share_within(d3, L, np.array([1.0, 0, 0]), 20, mask=[True, False]) == 1.0
    np.testing.assert_allclose(nw.line_angle_deg(d3, np.array([1.0, 1.0, 0])), [45, 45])


def test_crack_graph_of_a_simulation_uses_one_point_per_root():
    from sim import CrackMesh, SimParams, UniformShrinkage, primitives, simulate

    pos, faces = primitives.plane(16, rng=1)
    res = simulate(CrackMesh(pos, faces), SimParams(toughness=0.8),
                   [UniformShrinkage(1.0, jitter=0.05)], seed=1)
    pts, edges = nw.crack_graph(res)
    assert edges.shape == res.crack_roots.shape and edges.shape[0] > 0
    np.testing.assert_array_equal(pts[edges], res.positions[res.crack_roots])
    assert pts.shape[0] == np.unique(res.crack_roots).size


def test_concat_graphs_pools_runs():
    pts, edges = grid_graph(3)
    P, E = nw.concat_graphs([(pts, edges), (pts + 10, edges)])
    assert P.shape[0] == 2 * pts.shape[0] and E.shape[0] == 2 * edges.shape[0]
    assert E[edges.shape[0]:].min() == pts.shape[0]
    d, L = nw.segments(P, E)
    assert np.isclose(L.sum(), 2 * nw.segments(pts, edges)[1].sum())


def test_angles_to_axis_on_a_cylinder():
    """A vertical segment is at 0 from the axis, a hoop segment at ±90°, a 30° helix at 30°."""
    r, th = 0.3, 0.4
    p = lambda t, z: np.array([r * np.cos(t), r * np.sin(t), z])  # noqa: E731
    dt = 1e-4
    pts = np.array([p(th, 0), p(th, 0.1), p(th, 0.5), p(th + dt, 0.5),
                    p(th, 0.8), p(th + dt, 0.8 + r * dt / np.tan(np.radians(30)))])
    edges = np.array([[0, 1], [2, 3], [4, 5]])
    ang = np.degrees(np.abs(nw.angles_to_axis(pts, edges, (0, 0, 1))))
    np.testing.assert_allclose(ang, [0, 90, 30], atol=1e-3)


def _sphere_segments(n=20000, seed=3):
    """Short segments in random tangent directions at random points of the unit sphere
    below 60° latitude: an isotropic pattern, (points, edges, latitude)."""
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    p = p[np.abs(p[:, 2]) < np.sin(np.radians(60))]
    t = np.cross(p, rng.standard_normal(p.shape))
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    pts = np.vstack([p - 1e-4 * t, p + 1e-4 * t])
    k = p.shape[0]
    return pts, np.column_stack([np.arange(k), k + np.arange(k)]), np.arcsin(np.abs(p[:, 2]))


def test_angles_to_meridian_see_no_direction_in_an_isotropic_pattern_on_a_sphere():
    """On a sphere the angle to the meridian of isotropic segments has m2 ≈ 0 at every
    latitude; the cylinder-style angle to the axis stretches directions towards the
    parallels: ⟨cos 2θ⟩ = (c − 1)/(c + 1), c = cos(latitude)."""
    pts, edges, lat = _sphere_segments()
    _, L = nw.segments(pts, edges)
    mer = nw.angles_to_meridian(pts, edges, (0, 0, 1))
    assert max(nw.orientation_moments(mer, L).values()) < 0.02
    cyl = nw.angles_to_axis(pts, edges, (0, 0, 1))
    high = lat > np.radians(40)
    c = np.cos(lat[high])
    np.testing.assert_allclose(np.mean(np.cos(2 * cyl[high])), np.mean((c - 1) / (c + 1)),
                               atol=0.02)
    # a meridian segment is at 0, a parallel one at 90°
    q = lambda lt, lo: np.array([np.cos(lt) * np.cos(lo), np.cos(lt) * np.sin(lo),  # noqa: E731
                                 np.sin(lt)])
    pts = np.array([q(0.5, 0.2), q(0.5 + 1e-4, 0.2), q(0.7, 1.0), q(0.7, 1.0 + 1e-4)])
    ang = np.degrees(np.abs(nw.angles_to_meridian(pts, np.array([[0, 1], [2, 3]]), (0, 0, 1))))
    np.testing.assert_allclose(np.minimum(ang, 180 - ang), [0, 90], atol=1e-3)


def test_closed_end_share_counts_dangling_tips():
    #  0 — 1 — 2   and a branch 1 — 3; points 0 and 2 on the boundary, 3 a dangling tip
    edges = np.array([[0, 1], [1, 2], [1, 3]])
    on_b = np.array([True, False, True, False])
    assert nw.closed_end_share(edges, 4, on_b) == 2 / 3
    on_b[3] = True
    assert nw.closed_end_share(edges, 4, on_b) == 1.0
