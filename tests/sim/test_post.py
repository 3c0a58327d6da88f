"""Post-processing (Iben & O'Brien 2009, §5): gaps (Eq. 15), side walls, curl (Fig. 13),
thin-crack distances (glaze, Figs. 5–6) and crack-bounded cells — measured on real
simulation output."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sim import CrackMesh, CrackPolicy, SimParams, UniformShrinkage, geometry, post, primitives
from sim import simulate
from sim.crack import crack_node
from sim.post.curl import vertex_edges
from sim.post.thin import face_crack_edges


# ---------------------------------------------------------------- fixtures and helpers
@pytest.fixture(scope="module")
def mud():
    """A mud run on a 30 × 30 jittered plane (~150–200 events, well under a second)."""
    pos, faces = primitives.plane(30, rng=1)
    res = simulate(CrackMesh(pos, faces), SimParams(), [UniformShrinkage(1.0, jitter=0.05)],
                   seed=1)
    assert res.crack_roots.shape[0] > 50
    return res


@pytest.fixture(scope="module")
def h(mud):
    return geometry.mean_edge_length(mud.positions, mud.faces)


@pytest.fixture(scope="module")
def wide(mud, h):
    return post.widen_to(mud, 0.5 * h)


@pytest.fixture(scope="module")
def straight():
    """A plane cut by one straight crack from boundary to boundary (no relaxation)."""
    pos, faces = primitives.plane(12, rng=3)
    m = CrackMesh(pos, faces)
    normal = np.array([math.cos(0.5), math.sin(0.5), 0.0])
    v = int(np.argmin(np.linalg.norm(pos, axis=1)))
    ev = 1
    assert crack_node(m, v, normal, 0.0, 0.85, CrackPolicy(), ev, 0.0) is not None
    while m.tips and ev < 200:
        ev += 1
        assert crack_node(m, next(iter(m.tips)), normal, 0.0, 0.85, CrackPolicy(), ev, 0.0)
    res = m.result(n_events=ev, n_relax_steps=0, sim_time=0.0, stop_reason="test")
    ends = res.positions[res.crack_roots].reshape(-1, 3)
    assert not len(res.tips) and np.isclose(np.abs(ends).max(), 0.5)  # reached the boundary
    return res


def face_normals(pos, faces):
    p = pos[faces]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def side_faces(res, sides):
    """Face holding each crack side (E, 2) and that face's third vertex."""
    F = res.faces
    out_f = np.empty(len(sides), np.int64)
    out_o = np.empty(len(sides), np.int64)
    lookup = {}
    for f, tri in enumerate(F.tolist()):
        for k in range(3):
            lookup[frozenset((tri[k], tri[(k + 1) % 3]))] = (f, tri[(k + 2) % 3])
    for i, (a, b) in enumerate(sides.tolist()):
        out_f[i], out_o[i] = lookup[frozenset((a, b))]
    return out_f, out_o


def crack_root_keys(res):
    return {tuple(sorted(map(int, e))) for e in res.crack_roots}


def non_crack_edges(res):
    ed = vertex_edges(res.faces)
    r = res.vertex_root
    keys = crack_root_keys(res)
    ok = np.array([tuple(sorted((int(r[a]), int(r[b])))) not in keys for a, b in ed])
    return ed[ok]


# ------------------------------------------------------------------------- widening
def test_widen_opens_every_crack_edge(mud, wide):
    before = post.crack_openings(mud, mud.positions)
    after = post.crack_openings(mud, wide.positions)
    np.testing.assert_array_equal(before, 0.0)  # the sides coincide before widening
    assert np.all(after > before)


def test_widen_moves_each_side_away_from_the_crack(mud, wide):
    """Shrinkage pulls every side into its own material: the gap opens, never overlaps."""
    ok = []
    for sides in (mud.crack_side_a, mud.crack_side_b):
        _, opp = side_faces(mud, sides)
        p = mud.positions
        mid = p[sides].mean(axis=1)
        edge = p[sides[:, 1]] - p[sides[:, 0]]
        edge /= np.linalg.norm(edge, axis=1, keepdims=True)
        off = p[opp] - mid
        off -= np.einsum("ij,ij->i", off, edge)[:, None] * edge  # ⟂ to the crack line
        d = wide.displacement[sides].mean(axis=1)
        ok.append(np.einsum("ij,ij->i", d, off) > 0)
    ok = np.concatenate(ok)
    assert ok.mean() > 0.9, f"only {ok.mean():.2%} of crack sides move away from the crack"


def test_widen_does_not_tear_uncracked_edges(mud, wide, h):
    ed = non_crack_edges(mud)
    L = np.linalg.norm(mud.positions[ed[:, 0]] - mud.positions[ed[:, 1]], axis=1)
    dd = np.linalg.norm(wide.displacement[ed[:, 0]] - wide.displacement[ed[:, 1]], axis=1)
    strain = dd / L
    assert strain.max() < 2.0
    assert np.percentile(strain, 99) < 0.25
    # whereas across the cracks the sides part by up to half an edge from zero distance
    assert post.crack_openings(mud, wide.positions).max() == pytest.approx(0.5 * h)


def test_widen_no_face_flips_for_modest_gap(mud, wide):
    n0 = face_normals(mud.positions, mud.faces)
    n1 = face_normals(wide.positions, mud.faces)
    assert np.all(np.einsum("ij,ij->i", n0, n1) > 0)


@pytest.mark.parametrize("frac", [0.1, 0.5, 2.0])
def test_widen_to_hits_the_requested_gap(mud, h, frac):
    w = post.widen_to(mud, frac * h)
    got = post.crack_openings(mud, w.positions).max()
    assert abs(got / (frac * h) - 1.0) < 1e-9
    # Eq. 15 is linear in γ: twice γ, twice every opening
    w2 = post.widen(mud, 2 * w.gamma)
    np.testing.assert_allclose(post.crack_openings(mud, w2.positions),
                               2 * post.crack_openings(mud, w.positions), rtol=1e-12)


def test_widen_moves_nodes_on_the_surface(mud):
    """On a curved surface the applied displacement lies in each vertex's tangent plane."""
    p = mud.positions.copy()
    p[:, 2] = 0.3 * np.sin(3 * p[:, 0]) * np.cos(2 * p[:, 1])
    rng = np.random.default_rng(0)
    res = dataclasses.replace(mud, positions=p, displacement=rng.normal(size=p.shape))
    w = post.widen(res, 0.01)
    n = post.vertex_normals(p, res.faces)
    assert np.abs(np.einsum("ij,ij->i", w.displacement, n)).max() < 1e-12
    # the tangent part is the closest in-plane vector: what is removed is along n
    removed = 0.01 * res.displacement - w.displacement
    np.testing.assert_allclose(np.cross(removed, n), 0.0, atol=1e-12)
    np.testing.assert_allclose(w.positions, p + w.displacement)
    assert np.abs(n[:, 2]).min() > 0.5 and np.abs(n[:, 2]).max() < 1.0  # really curved


# ------------------------------------------------------------------------ side walls
def weld(mud, wide, walls):
    """Union mesh: surface vertices, then unwelded wall vertices; rims welded by position."""
    N = mud.positions.shape[0]
    rim = walls.depth == 0
    exact = {tuple(x): i for i, x in enumerate(wide.positions.tolist())}
    target = np.empty(walls.positions.shape[0], np.int64)
    for k in np.nonzero(rim)[0]:
        target[k] = exact[tuple(walls.positions[k].tolist())]
    n_bottom = int((~rim).sum())
    target[~rim] = N + np.arange(n_bottom)
    np.testing.assert_array_equal(target[rim], walls.source_vertex[rim])
    pos = np.concatenate([wide.positions, walls.positions[~rim]])
    return pos, target[walls.faces]


def edge_use(faces):
    """Map undirected edge → list of (face index, directed) for a face array."""
    use = {}
    for f, tri in enumerate(faces.tolist()):
        for k in range(3):
            a, b = tri[k], tri[(k + 1) % 3]
            use.setdefault((min(a, b), max(a, b)), []).append((f, (a, b)))
    return use


@pytest.mark.parametrize("proportional", [False, True])
def test_side_walls_are_watertight(mud, wide, h, proportional):
    walls = post.side_walls(mud, wide, 0.5 if proportional else 0.3 * h,
                            proportional=proportional)
    pos, wf = weld(mud, wide, walls)
    M = mud.faces.shape[0]
    union = np.concatenate([mud.faces, wf])
    use = edge_use(union)
    # every directed half-edge once: the union is edge-manifold and consistently oriented
    he = np.concatenate([union[:, [0, 1]], union[:, [1, 2]], union[:, [2, 0]]])
    assert np.unique(he, axis=0).shape[0] == he.shape[0]
    # every crack-side edge of the surface: one surface face + exactly one wall face
    for sides in (mud.crack_side_a, mud.crack_side_b):
        for a, b in sides.tolist():
            fs = [f for f, _ in use[(min(a, b), max(a, b))]]
            assert sum(f < M for f in fs) == 1 and sum(f >= M for f in fs) == 1
    # bottom edges (both ends below the rim) are shared by the two sides' walls
    N = mud.positions.shape[0]
    side_of = walls.face_side
    n_bottom_edges = 0
    for (a, b), lst in use.items():
        if a >= N and b >= N:
            n_bottom_edges += 1
            assert len(lst) == 2
            assert sorted(side_of[f - M] for f, _ in lst) == [0, 1]
    assert n_bottom_edges == mud.crack_roots.shape[0]
    # rim-to-bottom edges: two walls, except at crack ends on the mesh boundary
    vertical = [len(lst) for (a, b), lst in use.items() if (a < N) != (b < N)]
    assert max(vertical) == 2 and vertical.count(1) <= 2 * len(vertical) // 10


def test_side_wall_depths(mud, wide, h):
    d = 0.3 * h
    walls = post.side_walls(mud, wide, d)
    rim = walls.source_vertex >= 0
    np.testing.assert_array_equal(walls.depth[rim], 0.0)
    np.testing.assert_array_equal(walls.positions[rim], wide.positions[walls.source_vertex[rim]])
    np.testing.assert_allclose(walls.depth[~rim], d)
    # plane z = 0 with outward normal +z: bottoms lie at the crack line, d below
    bot = walls.positions[~rim]
    roots = walls.vertex_root[~rim]
    np.testing.assert_allclose(bot[:, :2], mud.positions[roots, :2], atol=1e-15)
    np.testing.assert_allclose(bot[:, 2], -d, rtol=1e-12)
    assert set(roots.tolist()) == set(mud.crack_roots.ravel().tolist())
    # proportional: depth × mean opening of the crack edges at each root
    pw = post.side_walls(mud, wide, 2.0, proportional=True)
    op = post.crack_openings(mud, wide.positions)
    for k in np.nonzero(pw.source_vertex < 0)[0][:50]:
        r = pw.vertex_root[k]
        inc = np.nonzero((mud.crack_roots == r).any(axis=1))[0]
        assert pw.depth[k] == pytest.approx(2.0 * op[inc].mean(), rel=1e-12)
        assert pw.positions[k, 2] == pytest.approx(-pw.depth[k], rel=1e-12)


def test_side_wall_normals_point_into_the_gap(mud, wide, h):
    walls = post.side_walls(mud, wide, 0.3 * h)
    n = face_normals(walls.positions, walls.faces)
    e, s = walls.face_edge, walls.face_side
    ma = wide.positions[mud.crack_side_a].mean(axis=1)
    mb = wide.positions[mud.crack_side_b].mean(axis=1)
    own = np.where(s[:, None] == 0, ma[e], mb[e])
    other = np.where(s[:, None] == 0, mb[e], ma[e])
    dots = np.einsum("ij,ij->i", n, other - own)
    assert (dots > 0).mean() > 0.9
    # and out of the material: away from the side's own face
    f, opp = side_faces(mud, np.where(s[:, None] == 0, mud.crack_side_a[e], mud.crack_side_b[e]))
    into_own = wide.positions[opp] - own
    assert (np.einsum("ij,ij->i", n, into_own) < 0).mean() > 0.9


# ------------------------------------------------------------------------------ curl
def test_curl_heights_rings_and_decay(mud, wide):
    lift, falloff, rings = 0.5, 0.5, 3
    c = post.curl(mud, wide, lift, falloff, rings)
    assert np.all(c.height >= 0)
    rim = np.unique(np.concatenate([mud.crack_side_a, mud.crack_side_b]))
    np.testing.assert_array_equal(np.nonzero(c.ring == 0)[0], rim)
    np.testing.assert_allclose(c.height[rim], lift * np.linalg.norm(wide.displacement[rim], axis=1))
    assert c.height.max() == c.height[rim].max()
    # graph distance to the rim, by breadth-first search on the cracked mesh's edges
    nbr = {v: set() for v in range(mud.positions.shape[0])}
    for a, b in vertex_edges(mud.faces).tolist():
        nbr[a].add(b)
        nbr[b].add(a)
    dist = {int(v): 0 for v in rim}
    front = list(dist)
    while front:
        nxt = []
        for v in front:
            for z in nbr[v]:
                if z not in dist:
                    dist[z] = dist[v] + 1
                    nxt.append(z)
        front = nxt
    ring = np.array([dist.get(v, 10**9) for v in range(len(nbr))])
    np.testing.assert_array_equal(c.ring, np.where(ring <= rings, ring, -1))
    for k in range(1, rings + 1):
        vs = np.nonzero(c.ring == k)[0]
        assert vs.size > 0
        want = [falloff * max(c.height[z] for z in nbr[v] if c.ring[z] == k - 1) for v in vs]
        np.testing.assert_allclose(c.height[vs], want, rtol=1e-15)
        assert c.height[vs].max() <= falloff**k * c.height[rim].max() * (1 + 1e-12)
    beyond = c.ring < 0
    assert beyond.sum() > 0
    np.testing.assert_array_equal(c.height[beyond], 0.0)
    np.testing.assert_array_equal(c.positions[beyond], wide.positions[beyond])
    # a flat plane's normal is +z: the lift is vertical
    np.testing.assert_allclose(c.positions - wide.positions,
                               np.column_stack([0 * c.height, 0 * c.height, c.height]), atol=1e-15)


def test_curl_never_crosses_a_crack(mud, wide):
    ids = post.cells(mud)
    vcell = np.empty(mud.positions.shape[0], np.int64)
    vcell[mud.faces.ravel()] = np.repeat(ids, 3)
    counts = np.bincount(ids)
    c0 = int(np.argsort(counts)[len(counts) // 2])  # a middling cell
    keep = vcell == c0
    full = post.curl(mud, wide, rings=6)
    assert np.any(full.height[~keep] > 0)  # without masking, other cells lift too
    one = dataclasses.replace(wide, displacement=np.where(keep[:, None], wide.displacement, 0))
    c = post.curl(mud, one, rings=6)
    assert np.any(c.height[keep] > 0)
    np.testing.assert_array_equal(c.height[~keep], 0.0)


def test_curl_smoothing_removes_speckle_and_keeps_cracks(mud, wide):
    """smooth > 0: the heights vary less from a vertex to its neighbours (the ring rule's
    speckle), stay within [0, the unsmoothed max], and still never cross a crack."""
    raw = post.curl(mud, wide, 0.5, 0.5, 3)
    sm = post.curl(mud, wide, 0.5, 0.5, 3, smooth=3)
    ed = vertex_edges(mud.faces)

    def roughness(h):
        return np.mean((h[ed[:, 0]] - h[ed[:, 1]]) ** 2)

    assert roughness(sm.height) < 0.5 * roughness(raw.height)
    assert sm.height.min() >= 0 and sm.height.max() <= raw.height.max()
    np.testing.assert_array_equal(sm.ring, raw.ring)
    # a single lifted cell stays the only lifted cell
    ids = post.cells(mud)
    vcell = np.empty(mud.positions.shape[0], np.int64)
    vcell[mud.faces.ravel()] = np.repeat(ids, 3)
    keep = vcell == int(np.argsort(np.bincount(ids))[len(np.bincount(ids)) // 2])
    one = dataclasses.replace(wide, displacement=np.where(keep[:, None], wide.displacement, 0))
    c = post.curl(mud, one, rings=3, smooth=3)
    assert np.any(c.height[keep] > 0)
    np.testing.assert_array_equal(c.height[~keep], 0.0)
    with pytest.raises(ValueError, match="smooth"):
        post.curl(mud, wide, smooth=-1)


def test_curl_zero_rings_lifts_rims_only(mud, wide):
    c = post.curl(mud, wide, lift=1.0, rings=0)
    assert set(np.nonzero(c.height > 0)[0]) <= set(np.nonzero(c.ring == 0)[0])
    assert np.all(c.ring <= 0)


# ------------------------------------------------------------------------ thin cracks
def ref_distance(p, a, b):
    """Point-segment distance: perpendicular foot if inside, else the nearer end."""
    ab = b - a
    t = np.dot(p - a, ab) / np.dot(ab, ab)
    if 0 <= t <= 1:
        return np.linalg.norm(np.cross(p - a, ab)) / np.linalg.norm(ab)
    return min(np.linalg.norm(p - a), np.linalg.norm(p - b))


def test_thin_cracks(mud):
    th = post.thin_crack_data(mud)
    N = mud.positions.shape[0]
    assert (th.face_source[1:] >= th.face_source[:-1]).all()
    counts = np.bincount(th.face_source, minlength=mud.faces.shape[0])
    n_crack_in = (face_crack_edges(mud) >= 0).sum(axis=1)
    assert (n_crack_in >= 2).sum() > 0  # the run has faces to split
    np.testing.assert_array_equal(counts, np.where(n_crack_in >= 2, 3, 1))
    # every output face has at most one crack edge (centroids are new, root-less vertices)
    root = np.concatenate([mud.vertex_root, -1 - np.arange(th.positions.shape[0] - N)])
    keys = crack_root_keys(mud)
    n_out = np.zeros(th.faces.shape[0], int)
    for f, tri in enumerate(th.faces.tolist()):
        for k in range(3):
            e = tuple(sorted((int(root[tri[k]]), int(root[tri[(k + 1) % 3]]))))
            if e in keys:
                n_out[f] += 1
                ce = (mud.crack_roots == e).all(1) | (mud.crack_roots[:, ::-1] == e).all(1)
                assert th.crack_edge[f] == np.nonzero(ce)[0][0]
                a, b = th.positions[tri[k]], th.positions[tri[(k + 1) % 3]]
                o = tri[(k + 2) % 3]
                assert th.corner_distance[f, k] == 0 and th.corner_distance[f, (k + 1) % 3] == 0
                assert th.corner_distance[f, (k + 2) % 3] == pytest.approx(
                    ref_distance(th.positions[o], a, b), rel=1e-12)
                assert th.corner_distance[f, (k + 2) % 3] > 0
    assert n_out.max() == 1
    assert np.all(np.isinf(th.corner_distance[n_out == 0]))
    np.testing.assert_array_equal(th.crack_edge < 0, n_out == 0)
    # area and orientation preserved
    a_in = 0.5 * np.linalg.norm(face_normals(mud.positions, mud.faces), axis=1)
    n_out_f = face_normals(th.positions, th.faces)
    a_out = np.bincount(th.face_source, 0.5 * np.linalg.norm(n_out_f, axis=1))
    np.testing.assert_allclose(a_out, a_in, rtol=1e-12)
    assert a_out.sum() == pytest.approx(a_in.sum(), rel=1e-12)
    n_in = face_normals(mud.positions, mud.faces)[th.face_source]
    assert np.all(np.einsum("ij,ij->i", n_in, n_out_f) > 0)
    # a finite stand-in for "no crack" where a format cannot hold inf
    fin = post.thin_crack_data(mud, no_crack_distance=10.0)
    assert np.all(np.isfinite(fin.corner_distance))
    np.testing.assert_array_equal(fin.corner_distance[n_out == 0], 10.0)


def test_point_segment_distance_matches_reference():
    rng = np.random.default_rng(3)
    p, a, b = rng.normal(size=(3, 200, 3))
    got = post.point_segment_distance(p, a, b)
    want = [ref_distance(*x) for x in zip(p, a, b)]
    np.testing.assert_allclose(got, want, rtol=1e-12)


# ------------------------------------------------------------------------------ cells
def test_straight_crack_makes_two_cells(straight):
    ids, n = post.cells(straight, return_count=True)
    assert n == 2
    assert ids[0] == 0 and set(ids.tolist()) == {0, 1}
    # every crack edge has one cell on each side
    fa, _ = side_faces(straight, straight.crack_side_a)
    fb, _ = side_faces(straight, straight.crack_side_b)
    assert np.all(ids[fa] != ids[fb])
    # and faces well away from the (edge-snapped, slightly wandering) line split by side
    normal = np.array([math.cos(0.5), math.sin(0.5), 0.0])
    c = straight.positions[straight.faces].mean(axis=1) @ normal
    far = np.abs(c) > 0.15
    assert far.sum() > 0.5 * len(c)
    assert len(set(zip(ids[far].tolist(), np.sign(c[far]).tolist()))) == 2


def test_mud_cells(mud):
    ids, n = post.cells(mud, return_count=True)
    assert ids.dtype == np.int64 and ids.shape == (mud.faces.shape[0],)
    assert n >= 4
    np.testing.assert_array_equal(np.unique(ids), np.arange(n))
    _, first = np.unique(ids, return_index=True)
    assert np.all(np.diff(first) > 0)  # numbered by lowest face index
    # faces that share an uncracked edge are in one cell
    use = edge_use(mud.faces)
    keys = crack_root_keys(mud)
    r = mud.vertex_root
    n_joined = 0
    for (a, b), lst in use.items():
        if len(lst) == 2:
            assert tuple(sorted((int(r[a]), int(r[b])))) not in keys  # sides are distinct
            assert ids[lst[0][0]] == ids[lst[1][0]]
            n_joined += 1
    # and the count matches a union-find over those shared edges
    parent = list(range(len(ids)))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for lst in use.values():
        if len(lst) == 2:
            parent[find(lst[0][0])] = find(lst[1][0])
    assert len({find(f) for f in range(len(ids))}) == n
    assert n_joined > 0


def test_uncracked_mesh():
    pos, faces = primitives.plane(6, rng=0)
    m = CrackMesh(pos, faces)
    res = m.result(n_events=0, n_relax_steps=0, sim_time=0.0, stop_reason="test")
    ids, n = post.cells(res, return_count=True)
    assert n == 1 and np.all(ids == 0)
    th = post.thin_crack_data(res)
    assert th.faces.shape == faces.shape and np.all(np.isinf(th.corner_distance))
    w = post.widen(res, 1.0)
    np.testing.assert_array_equal(w.positions, pos)
    assert post.side_walls(res, w, 0.1).faces.shape == (0, 3)
    with pytest.raises(ValueError, match="crack edge"):
        post.widen_to(res, 0.1)


# ------------------------------------------------------------------------ validation
def test_parameters_are_validated(mud, wide):
    bad = [
        (lambda: post.widen(mud, -1.0), "gamma"),
        (lambda: post.widen(mud, math.nan), "gamma"),
        (lambda: post.widen(mud.positions, 1.0), "result"),
        (lambda: post.widen_to(mud, 0.0), "max_gap"),
        (lambda: post.widen_to(mud, math.inf), "max_gap"),
        (lambda: post.side_walls(mud, wide, 0.0), "depth"),
        (lambda: post.side_walls(mud, mud.positions, 0.1), "widened"),
        (lambda: post.curl(mud, wide, lift=-1), "lift"),
        (lambda: post.curl(mud, wide, falloff=1.5), "falloff"),
        (lambda: post.curl(mud, wide, rings=-1), "rings"),
        (lambda: post.curl(mud, wide, rings=1.5), "rings"),
        (lambda: post.curl(mud, wide.positions), "widened"),
        (lambda: post.thin_crack_data(mud, no_crack_distance=0.0), "no_crack_distance"),
        (lambda: post.thin_crack_data(mud, no_crack_distance=math.nan), "no_crack_distance"),
        (lambda: post.cells(None), "result"),
    ]
    for call, name in bad:
        with pytest.raises(ValueError, match=name):
            call()


# ---------------------------------------------------------------- shaped gaps
def _tips_and_far_pairs(res, h):
    """Crack-graph tips (degree 1, not on a boundary) and the pairs of consecutive edges of
    a chain that lie more than five edge lengths from every tip."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    from sim import network as nw

    pts, e = nw.crack_graph(res)
    deg = nw.degrees_of(e, pts.shape[0])
    bnd = np.zeros(res.positions.shape[0], bool)
    bnd[res.vertex_root[(res.vertex_flags & 3) != 0]] = True  # FREE | FIXED
    tips = np.nonzero((deg == 1) & ~bnd[np.unique(res.crack_roots)])[0]
    L = np.linalg.norm(pts[e[:, 1]] - pts[e[:, 0]], axis=1)
    A = coo_matrix((np.r_[L, L], (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                   shape=(pts.shape[0],) * 2).tocsr()
    s = dijkstra(A, directed=False, indices=tips, min_only=True)
    far = (s[e] > 5 * h).all(axis=1)
    pairs = [(a, b) for _, es in nw.chains(e) for a, b in zip(es[:-1], es[1:]) if far[a] and far[b]]
    return np.nonzero(np.isin(e, tips).any(axis=1))[0], np.array(pairs)


@pytest.fixture(scope="module")
def shaped(mud, h):
    return post.widen_to(mud, 0.5 * h, shape=post.GapShape())


def test_shaped_gaps_hit_the_requested_width(mud, h, shaped):
    op = post.crack_openings(mud, shaped.positions)
    assert math.isclose(op.max(), 0.5 * h, rel_tol=1e-9)


def test_shaped_gaps_taper_at_tips_and_vary_smoothly_along_cracks(mud, h, shaped, wide):
    """Tips close gradually (√ profile over four edges), and away from tips consecutive
    edges of a crack open alike — more so than with the paper's raw widening (Eq. 15
    sums each part's own displacement history, so a crack that grew late is narrow)."""
    tip_edges, pairs = _tips_and_far_pairs(mud, h)
    assert tip_edges.size > 5 and pairs.shape[0] > 50
    op = post.crack_openings(mud, shaped.positions) / (0.5 * h)
    raw = post.crack_openings(mud, wide.positions) / (0.5 * h)
    assert op[tip_edges].max() < 0.3 and op[tip_edges].max() < raw[tip_edges].max()
    jump, jump_raw = (np.abs(x[pairs[:, 0]] - x[pairs[:, 1]]) for x in (op, raw))
    assert jump.mean() < 0.8 * jump_raw.mean() and np.percentile(jump, 95) < 0.16


def test_shaped_gaps_keep_the_outline(mud, shaped):
    """Open-boundary vertices do not move across the boundary (the widened surface still
    covers its UV chart); cracks that reach it open along it."""
    b = (mud.vertex_flags & 1) != 0  # FREE
    x, y = mud.positions[:, 0], mud.positions[:, 1]
    d = shaped.displacement
    on_x = b & np.isclose(np.abs(x), 0.5) & ~np.isclose(np.abs(y), 0.5)
    on_y = b & np.isclose(np.abs(y), 0.5) & ~np.isclose(np.abs(x), 0.5)
    assert np.abs(d[on_x, 0]).max() < 1e-12 and np.abs(d[on_y, 1]).max() < 1e-12
    ends = on_x & ((mud.vertex_flags & 4) != 0)  # crack ends on the boundary open along it
    assert ends.any() and np.abs(d[ends, 1]).max() > 0


def test_proportional_walls_close_at_tips(mud, h, shaped):
    """Walls as deep as their gap is wide: at a tip the groove closes (depth → 0)."""
    w = post.side_walls(mud, shaped, 3.0, proportional=True)
    bottom = w.source_vertex < 0
    op = post.crack_openings(mud, shaped.positions)
    assert math.isclose(w.depth[bottom].max(), 3.0 * op.max(), rel_tol=0.05) or \
        w.depth[bottom].max() <= 3.0 * op.max() + 1e-12
    tip_roots = set(np.asarray(mud.tips).tolist())
    tip_bottoms = np.isin(w.vertex_root, list(tip_roots)) & bottom
    if tip_bottoms.any():
        assert w.depth[tip_bottoms].max() < 0.5 * w.depth[bottom].max()


def test_gap_shape_is_validated():
    with pytest.raises(ValueError, match="taper_edges"):
        post.GapShape(taper_edges=0.0)
    with pytest.raises(ValueError, match="spread_rings"):
        post.GapShape(spread_rings=-1)


def test_gap_floor_opens_every_crack_at_least_that_wide(mud, h):
    """GapShape.min_fraction: away from tips no crack is narrower than the floor."""
    w = post.widen_to(mud, 0.5 * h, shape=post.GapShape(min_fraction=0.4))
    op = post.crack_openings(mud, w.positions) / (0.5 * h)
    tip_edges, pairs = _tips_and_far_pairs(mud, h)
    far = np.setdiff1d(np.unique(pairs), tip_edges)
    assert op[far].min() > 0.3 and math.isclose(op.max(), 1.0, rel_tol=1e-9)


def test_a_runaway_vertex_does_not_shrink_every_gap(mud, h):
    """GapShape.outlier_factor: one crack vertex with 60× the typical displacement (as a
    corner hanging on one face accumulates, Eq. 15) must not set the widest opening —
    the other cracks keep their widths instead of becoming hairlines (without the limit
    they shrink several-fold)."""
    shape = post.GapShape()
    base = post.crack_openings(mud, post.widen_to(mud, 0.5 * h, shape=shape).positions)
    sides = np.unique(np.concatenate([mud.crack_side_a.ravel(), mud.crack_side_b.ravel()]))
    sides = sides[sides >= 0]
    v = int(sides[np.argmin(np.linalg.norm(mud.positions[sides, :2], axis=1))])  # inside
    disp = mud.displacement.copy()
    typical = np.median(np.linalg.norm(disp[sides], axis=1))
    disp[v] += 60.0 * typical * np.array([0.6, 0.8, 0.0])
    bad = dataclasses.replace(mud, displacement=disp)
    kept = post.crack_openings(bad, post.widen_to(bad, 0.5 * h, shape=shape).positions)
    lost = post.crack_openings(bad, post.widen_to(
        bad, 0.5 * h, shape=dataclasses.replace(shape, outlier_factor=None)).positions)
    assert np.median(kept) > 0.7 * np.median(base)
    assert np.median(lost) < 0.5 * np.median(base)
    with pytest.raises(ValueError, match="outlier_factor"):
        post.GapShape(outlier_factor=0.0)
