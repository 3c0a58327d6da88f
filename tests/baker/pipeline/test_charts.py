"""Per-chart texel ownership (baker.pipeline.charts): charts of an input's own UVs packed
closer than a texel never share a texel, padding fills a texel only from its own chart,
and a bake of such a packing equals, chart by chart, the bake of the same charts moved
apart by whole texels."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import egl_or_skip

from baker.pipeline import pad
from baker.pipeline.bake import bake
from baker.pipeline.charts import chart_owners, uv_charts
from baker.pipeline.load import load_mesh_arrays
from baker.pipeline.raster import rasterize
from baker.pipeline.settings import BakeSettings, Pass
from sim import SimParams, UniformShrinkage

MUD = [Pass(SimParams(), (UniformShrinkage(1.0, jitter=0.05),))]

R = 128          # map size
N = 6            # quads per cube-face edge
W = 18.3         # chart edge in texels: not whole, so chart borders cross texels
#: per cube face: its (column, row) in the packing, UV rotation (× 90°), mirrored
LAYOUT = [((0, 0), 0, False), ((1, 0), 1, False), ((2, 0), 2, True),
          ((0, 1), 3, True), ((1, 1), 0, True), ((2, 1), 1, False)]
GAP_01, GAP_12, GAP_ROWS = 0.0, 0.25, 0.5   # texels between neighbouring charts


def packed_cube(spread: bool):
    """A bulged cube of 6 × N² quads whose faces are six UV charts, rotated and mirrored
    against each other.  Packed: touching (0), 0.25 and 0.5 texels apart; ``spread``: each
    chart moved by whole texels (``offsets`` (6, 2), (du, dv) in texels) to lie ≥ 10 texels
    from the others, so its texels sample it exactly as packed.  Returns positions,
    faces, uv, offsets, the chart (cube face) of each face."""
    g = np.linspace(-1, 1, N + 1)
    s, t = (a.ravel() for a in np.meshgrid(g, g, indexing="xy"))
    one = np.ones_like(s)
    sides = [np.stack([s, t, one], 1), np.stack([-s, t, -one], 1), np.stack([one, t, -s], 1),
             np.stack([-one, t, s], 1), np.stack([s, one, -t], 1), np.stack([s, -one, t], 1)]
    q = np.arange(N * N)
    a = (q // N) * (N + 1) + q % N
    quad = np.stack([a, a + 1, a + N + 2, a + N + 1], 1)
    tri = np.concatenate([quad[:, [0, 1, 2]], quad[:, [0, 2, 3]]])
    col_x = [2.0, 2.0 + W + GAP_01, 2.0 + 2 * W + GAP_01 + GAP_12]
    row_y = [2.0, 2.0 + W + GAP_ROWS]
    pos, faces, uv, offs = [], [], [], []
    for k, (p, ((cx, cy), rot, mirror)) in enumerate(zip(sides, LAYOUT)):
        u, v = (s + 1) / 2, (t + 1) / 2
        for _ in range(rot):
            u, v = v, 1 - u
        if mirror:
            u = 1 - u
        off = np.round([10.0 + 30 * cx - col_x[cx], 10.0 + 30 * cy - row_y[cy]]) if spread \
            else np.zeros(2)
        uv.append((np.stack([col_x[cx] + W * u, row_y[cy] + W * v], 1) + off) / R)
        faces.append(tri + sum(x.shape[0] for x in pos))
        pos.append(p)
        offs.append(off)
    P = np.concatenate(pos)
    # an asymmetric bulge: no tangent-sharing decision at the cube's corners sits on a
    # knife-edge that the UVs' last bits could tip
    P = P * (1 + 0.08 * np.sin(1.3 * P[:, :1] + 2.1 * P[:, 1:2] + 0.7 * P[:, 2:]))
    return (P, np.concatenate(faces), np.concatenate(uv), np.array(offs, np.int64),
            np.repeat(np.arange(6), tri.shape[0]))


# --------------------------------------------------------------------------- charts

def test_uv_charts_join_faces_across_shared_uv_edges_only():
    pos, faces, uv, _, cube_face = packed_cube(spread=False)
    charts = uv_charts(faces, uv, np.arange(pos.shape[0]))
    np.testing.assert_array_equal(charts, cube_face)           # one chart per cube face
    # a file that repeats every vertex per face (no shared index) still gives whole charts
    flat = np.arange(3 * faces.shape[0]).reshape(-1, 3)
    weld = np.unique(pos, axis=0, return_inverse=True)[1].reshape(-1)
    np.testing.assert_array_equal(uv_charts(flat, uv[faces].reshape(-1, 2), weld[faces].ravel()),
                                  cube_face)
    # mirrored halves stacked on the same UVs meet in UV only: two charts
    quad_uv = np.array([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]])
    two = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    np.testing.assert_array_equal(uv_charts(two, np.concatenate([quad_uv, quad_uv]),
                                            np.arange(8)), [0, 0, 1, 1])


# --------------------------------------------------------------------------- raster

def _two_rects(gap_texels: float, res: int):
    """Two rectangles whose shared border crosses a texel column, ``gap`` texels apart."""
    x = 0.5 + 0.3 / res
    A = np.array([[0.1, 0.1], [x, 0.1], [x, 0.9], [0.1, 0.9]])
    B = A.copy()
    B[:, 0] = [x + gap_texels / res, 0.9, 0.9, x + gap_texels / res]
    uv = np.concatenate([A, B])
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    rng = np.random.default_rng(3)
    attrs = rng.random((8, 3)).astype(np.float32)
    return uv, attrs, faces


@pytest.mark.parametrize("ss", [2, 4])
@pytest.mark.parametrize("gap", [0.0, 0.25, 0.5])
def test_owned_texels_hold_only_their_owners_samples(gl, ss, gap):
    res = 16
    uv, attrs, faces = _two_rects(gap, res)
    owner = np.array([0, 0, 1, 1])
    joint = rasterize(uv, attrs, faces, res, supersample=ss, owner=owner)
    alone = [rasterize(uv, attrs, faces[owner == c], res, supersample=ss) for c in (0, 1)]
    covered = joint.coverage > 0
    assert set(np.unique(joint.owner[covered])) == {0, 1}
    assert np.all(joint.owner[~covered] == -1)
    for c in (0, 1):
        mine = joint.owner == c
        # exactly the values (and coverage) of the chart drawn alone: no texel mixes two
        np.testing.assert_array_equal(joint.values[mine], alone[c].values[mine])
        np.testing.assert_array_equal(joint.coverage[mine], alone[c].coverage[mine])
        # a texel goes to the chart with most of its samples, ties to the smaller id
        other = alone[1 - c].coverage[mine]
        assert np.all((alone[c].coverage[mine] > other)
                      | ((alone[c].coverage[mine] == other) & (c == 0)))
    # the plain raster averages both charts in the shared column: the case above is real
    plain = rasterize(uv, attrs, faces, res, supersample=ss)
    shared = (alone[0].coverage > 0) & (alone[1].coverage > 0)
    if shared.any():
        assert not np.allclose(plain.values[shared], joint.values[shared])


def test_prior_owner_decides_and_an_unsampled_texel_stays_its_owners(gl):
    res = 16
    uv, attrs, faces = _two_rects(0.25, res)
    owner = np.array([0, 0, 1, 1])
    prior = np.full((res, res), -1, np.int64)
    prior[:, 8] = 1                      # the shared column: chart 1's by decree
    prior[0, 0] = 0                      # outside both rectangles: owned, nothing drawn
    r = rasterize(uv, attrs, faces, res, supersample=2, owner=owner, prior=prior)
    np.testing.assert_array_equal(r.owner[2:14, 8], 1)
    alone = rasterize(uv, attrs, faces[2:], res, supersample=2)
    np.testing.assert_array_equal(r.values[2:14, 8], alone.values[2:14, 8])
    assert r.owner[0, 0] == 0 and r.coverage[0, 0] == 0
    with pytest.raises(ValueError, match="owner"):
        rasterize(uv, attrs, faces, res, owner=[0, 1])
    with pytest.raises(ValueError, match="prior"):
        rasterize(uv, attrs, faces, res, prior=prior)


def test_owned_raster_does_not_depend_on_the_tiling(gl):
    pos, faces, uv, _, cube_face = packed_cube(spread=False)
    tri = uv[faces].reshape(-1, 2)
    flat = np.arange(tri.shape[0]).reshape(-1, 3)
    attrs = np.random.default_rng(1).random((tri.shape[0], 2)).astype(np.float32)
    prior = chart_owners(faces, uv, cube_face, R, 2)
    prior[prior == 3] = -1                              # some texels decided by the samples
    one = rasterize(tri, attrs, flat, R, supersample=2, owner=cube_face, prior=prior)
    tiled = rasterize(tri, attrs, flat, R, supersample=2, owner=cube_face, prior=prior,
                      tile_size=23)
    np.testing.assert_array_equal(tiled.values, one.values)
    np.testing.assert_array_equal(tiled.coverage, one.coverage)
    np.testing.assert_array_equal(tiled.owner, one.owner)
    np.testing.assert_array_equal(one.owner[prior >= 0], prior[prior >= 0])


def test_chart_owners_of_the_packed_cube_follow_its_charts(gl):
    pos, faces, uv, _, cube_face = packed_cube(spread=False)
    own = chart_owners(faces, uv, cube_face, R, 2)
    assert set(np.unique(own)) == set(range(-1, 6))
    # each chart owns about its area (W² texels); a shared texel column goes to one
    areas = np.bincount(own[own >= 0], minlength=6)
    assert np.all(np.abs(areas - W * W) < 2 * 2 * W), areas


# --------------------------------------------------------------------------- padding

def test_padding_fills_a_texel_only_from_its_own_chart():
    """Chart 0's lower border is all crack; beyond the footprint, below it, its padding
    takes chart 0's crack-free surface, not chart 1's nearer one; an empty texel chart 0
    owns is filled from chart 0 even where chart 1's texel is as near."""
    vals = np.zeros((16, 20, 1), np.float32)
    cov = np.zeros((16, 20), np.float32)
    owner = np.full((16, 20), -1, np.int64)
    cov[2:10, 2:9], vals[2:10, 2:9], owner[2:10, 2:9] = 1, 1.0, 0        # chart 0 = 1.0
    crack = np.zeros((16, 20), np.float32)
    crack[8:10, 2:9], vals[8:10, 2:9] = 1.0, 7.0                          # its lower border
    cov[2:10, 10:18], vals[2:10, 10:18], owner[2:10, 10:18] = 1, 2.0, 1  # chart 1 = 2.0
    owner[5, 9] = 0                                 # chart 0's, between the two, not drawn
    out = pad.dilate_crack_free(vals, cov, 6, crack, owner=owner, background=-1.0)
    assert out[5, 9, 0] == 1.0                      # its own chart, not the neighbour
    assert out[11, 5, 0] == 7.0                     # within the footprint: the crack itself
    # 4 texels below chart 0's corner: chart 1's surface is nearer (√20 against 6), but
    # the texel is chart 0's padding: chart 0's crack-free surface
    assert out[13, 8, 0] == 1.0
    plain = pad.dilate_crack_free(vals, cov, 6, crack, background=-1.0)
    assert plain[13, 8, 0] == 2.0                   # without owners: the neighbour's
    assert np.all(out[2:10, 19, 0] == 2.0)          # chart 1's padding: chart 1
    assert out[15, 0, 0] == -1.0                    # beyond the padding: background
    np.testing.assert_array_equal(out[cov > 0], vals[cov > 0])


def test_ao_blur_stays_within_each_chart():
    """One chart full of crack occlusion beside a clean one, 0.5 texel apart at most: the
    clean chart's texels stay unblurred (a plain blur darkens its border), a constant
    stays constant, and texels of no chart keep the plain blur."""
    from scipy.ndimage import gaussian_filter

    from baker.pipeline.maps import chart_blur

    occ = np.zeros((20, 30))
    charts = np.full((20, 30), -1, np.int64)
    charts[2:18, 2:14], occ[2:18, 2:14] = 0, 1.0
    charts[2:18, 14:28] = 1
    covered = charts >= 0
    covered[2:18, 2] = False                         # padding of chart 0: not averaged in
    occ[2:18, 2] = 5.0
    plain = gaussian_filter(occ, 2.0)
    out = chart_blur(occ, charts, 2.0, plain, covered)
    assert plain[10, 14] > 0.3                       # the leak the chart blur removes
    assert np.all(out[charts == 1] == 0.0)
    np.testing.assert_allclose(out[charts == 0], 1.0, atol=1e-12)
    np.testing.assert_array_equal(out[charts < 0], plain[charts < 0])


# --------------------------------------------------------------------------- bake

#: the packed cube's bakes: wide gaps (widening slides S past its charts' borders) at 2×
#: and 4× supersampling, and thin crack lines (glaze's mask mode)
CASES = {"gaps-2": dict(supersample=2, max_gap=1.5), "gaps-4": dict(supersample=4, max_gap=1.5),
         "lines-4": dict(supersample=4, mask_mode="lines", line_width_px=1.5)}


@pytest.fixture(scope="module")
def cube_bakes():
    egl_or_skip()
    out = {}
    for case, kw in CASES.items():
        for spread in (False, True):
            pos, faces, uv, offs, _ = packed_cube(spread)
            s = BakeSettings(resolution=R, sim_triangles=3000, keep_uvs=True, **kw)
            out[case, spread] = (bake(load_mesh_arrays(pos, faces, uv, name="cube"),
                                      passes=MUD, settings=s, seed=3), offs)
    return out


def _chart_border_points(faces, uv, charts, per_edge=8):
    """(P, 2) points on the UV border edges of every chart and (P,) their chart."""
    key = {}
    for f, tri in enumerate(faces.tolist()):
        for k in range(3):
            key.setdefault(tuple(sorted((tri[k], tri[(k + 1) % 3]))), []).append(f)
    pts, ch = [], []
    for (a, b), fs in key.items():
        if len(fs) == 1:
            for t in np.linspace(0.02, 0.98, per_edge):
                pts.append((1 - t) * uv[a] + t * uv[b])
                ch.append(charts[fs[0]])
    return np.asarray(pts), np.asarray(ch)


@pytest.mark.parametrize("case", list(CASES))
def test_packed_charts_bake_as_if_apart(cube_bakes, case):
    """Charts touching or 0.25 / 0.5 texels apart: every texel a chart owns (covered or
    padded) holds exactly what that chart alone gives it — the bake of the same charts
    moved apart by whole texels —, in the normal map, the crack mask and every other
    map; so a bilinear sample at a chart's border reads no mix of two charts and no
    crack copied across from a neighbour (no solid blocks), only whole texels of one
    chart or another."""
    packed, _ = cube_bakes[case, False]
    apart, offs = cube_bakes[case, True]
    np.testing.assert_array_equal(packed.sim.crack_roots, apart.sim.crack_roots)
    assert packed.sim.crack_roots.shape[0] > 50
    owner = packed.charts
    assert set(np.unique(owner)) == set(range(-1, 6))
    compared = 0
    for name in ("normal", "crack_mask", "ao", "height", "cell_id", "crack_age"):
        a = packed.maps[name].values()
        b = apart.maps[name].values()
        tol = 1e-3 * max(1.0, float(np.abs(b).max()))
        for c in range(6):
            ys, xs = np.nonzero((owner == c) & (packed.coverage > 0))
            ty, tx = ys + offs[c, 1], xs + offs[c, 0]
            assert np.all(apart.charts[ty, tx] == c)
            d = np.abs(a[ys, xs] - b[ty, tx]).max(axis=-1)
            assert d.max() <= tol, f"{name}, chart {c}: {np.sum(d > tol)} texels mix charts"
            compared += ys.size
    assert compared > 5 * 6 * 300
    # padded texels: a value of their own chart, never another's (normal map)
    n_p, n_a = packed.maps["normal"].values(), apart.maps["normal"].values()
    padded = (owner >= 0) & (packed.coverage <= 0)
    assert padded.sum() > 100
    for c in range(6):
        mine = {tuple(v) for v in n_a[apart.charts == c].round(5)}
        for v in n_p[padded & (owner == c)].round(5):
            assert tuple(v) in mine
    # bilinear footprints at the chart borders never reach an unowned (background) texel
    L = packed.L
    pts, _ = _chart_border_points(L.atlas_faces, L.uv, uv_charts(L.atlas_faces, L.uv,
                                                                  L.vmapping))
    p = pts * R - 0.5
    x0, y0 = np.floor(p[:, 0]).astype(int), np.floor(p[:, 1]).astype(int)
    for dy in (0, 1):
        for dx in (0, 1):
            assert np.all(owner[y0 + dy, x0 + dx] >= 0)


# --------------------------------------------------------------------------- every face a texel

def test_a_chart_between_the_samples_still_gets_its_texel(gl):
    """A cube face whose chart is 0.45 texels wide and sits between the 2 × 2 samples of
    its texel: none of its 72 faces (nor their simulation faces) hits a sample, yet every
    face gets a texel of its own chart, holding the chart's surface, and no texel another
    face covers is taken."""
    from conftest import faces_without_texels

    pos, faces, uv, _, cube_face = packed_cube(spread=True)
    tiny = cube_face == 5
    vs = np.unique(faces[cube_face == 5])
    lo = uv[vs].min(axis=0)
    uv[vs] = (np.array([100.27, 100.27]) + (uv[vs] - lo) / np.ptp(uv[vs], axis=0) * 0.45) / R
    s = BakeSettings(resolution=R, supersample=2, sim_triangles=3000, keep_uvs=True)
    r = bake(load_mesh_arrays(pos, faces, uv, name="cube"), passes=MUD, settings=s, seed=3)
    assert tiny.sum() == 2 * N * N
    assert faces_without_texels(r).size == 0
    assert r.charts[100, 100] == 5 and 0 < r.coverage[100, 100] <= 0.25
    n = r.maps["normal"].values()[100, 100]
    assert abs(np.linalg.norm(n) - 1) < 0.02 and n[2] > 0.5      # a surface normal
    # the other charts' texels are theirs (the same as without the tiny chart)
    others = (r.charts >= 0) & (r.charts < 5) & (r.coverage > 0)
    assert others.sum() > 5 * 300
    assert not any("no texel" in w for w in r.warnings)
