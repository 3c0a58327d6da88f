"""Rasterisation in UV space (baker.pipeline.raster).

Real EGL contexts throughout (Mesa's llvmpipe on CI); the GL tests skip only when
:class:`baker.pipeline.raster.EGLUnavailable` is raised, with its message as the reason.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from baker.formats import images
from baker.pipeline import raster
from baker.pipeline.raster import EGLUnavailable, context, rasterize, rasterize_lines

QUAD_UV = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
QUAD_FACES = np.array([[0, 1, 2], [0, 2, 3]])


def texel_centres(h, w):
    """(H, W) arrays of the u and v of texel centres (row 0 is v = 0)."""
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(h) + 0.5) / h
    return np.broadcast_to(u[None, :], (h, w)), np.broadcast_to(v[:, None], (h, w))


def random_mesh(n, rng, scale=0.05, channels=3):
    """n independent random triangles (own vertices) plus one large triangle reaching
    outside [0, 1]², random per-vertex attributes."""
    c = rng.random((n, 1, 2))
    tri = c + rng.normal(scale=scale, size=(n, 3, 2))
    tri = np.concatenate([tri, [[[-0.3, -0.2], [1.7, 0.4], [0.2, 1.9]]]])
    uv = tri.reshape(-1, 2)
    faces = np.arange(uv.shape[0]).reshape(-1, 3)
    attrs = rng.random((uv.shape[0], channels)).astype(np.float32)
    return uv, attrs, faces


# --------------------------------------------------------------------------- rasterize

def test_single_triangle_area_and_exact_constant(gl):
    res = 128
    uv = np.array([[0.1, 0.15], [0.85, 0.3], [0.3, 0.9]])
    e1, e2 = uv[1] - uv[0], uv[2] - uv[0]
    area = 0.5 * abs(e1[0] * e2[1] - e1[1] * e2[0]) * res * res
    perimeter = sum(np.linalg.norm(uv[i] - uv[i - 1]) for i in range(3)) * res
    const = np.array([0.3, -2.5, 1e3, 7.77, 1 / 3], np.float32)
    attrs = np.repeat(const[None], 3, axis=0)
    for ss in (1, 4):
        r = rasterize(uv, attrs, [[0, 1, 2]], res, supersample=ss)
        assert r.values.shape == (res, res, 5) and r.values.dtype == np.float32
        assert r.coverage.shape == (res, res) and r.coverage.dtype == np.float32
        covered = np.count_nonzero(r.coverage > 0)
        assert abs(covered - area) <= perimeter            # a 1-texel border
        full = r.coverage == 1.0
        assert full.sum() > 0.8 * area
        np.testing.assert_array_equal(r.values[full], np.broadcast_to(const, (full.sum(), 5)))
        # partial texels are coverage-normalised, so they hold the constant too
        np.testing.assert_allclose(r.values[r.coverage > 0], np.broadcast_to(
            const, (covered, 5)), rtol=1e-6)
        assert np.all(r.values[r.coverage == 0] == 0)
    # supersampled coverage integrates the area to well within a texel border
    assert abs(r.coverage.sum() - area) < 0.25 * perimeter


def test_linear_interpolation_is_exact_at_texel_centres(gl):
    h, w = 48, 80                                        # (H, W): not square on purpose
    u, v = texel_centres(h, w)
    attrs = QUAD_UV.astype(np.float32)                   # channel 0 = u, channel 1 = v
    for ss in (1, 2, 4):
        r = rasterize(QUAD_UV, attrs, QUAD_FACES, (h, w), supersample=ss)
        assert r.values.shape == (h, w, 2)
        np.testing.assert_array_equal(r.coverage, 1.0)
        assert np.abs(r.values[..., 0] - u).max() < 1e-4
        assert np.abs(r.values[..., 1] - v).max() < 1e-4


def test_many_channels_pack_into_several_targets(gl):
    for c in (1, 2, 3, 4, 5, 7, 8, 15, 16):
        weights = np.linspace(-1.0, 2.0, c)
        attrs = (QUAD_UV[:, :1] * weights[None, :] + np.arange(c)).astype(np.float32)
        r = rasterize(QUAD_UV, attrs, QUAD_FACES, 16, supersample=2)
        u, _ = texel_centres(16, 16)
        expected = u[..., None] * weights + np.arange(c)
        np.testing.assert_allclose(r.values, expected, atol=1e-5)
        np.testing.assert_array_equal(r.coverage, 1.0)


def test_orientation_follows_gltf_top_left_origin(gl):
    res = 64
    near_origin = np.array([[0.05, 0.05], [0.15, 0.05], [0.05, 0.15]])
    top_right = near_origin + [0.8, 0.0]
    r = rasterize(near_origin, np.ones((3, 1), np.float32), [[0, 1, 2]], res)
    rows, cols = np.nonzero(r.coverage)
    assert rows.max() < 0.2 * res and cols.max() < 0.2 * res      # top-left: small row index
    r = rasterize(top_right, np.ones((3, 1), np.float32), [[0, 1, 2]], res)
    rows, cols = np.nonzero(r.coverage)
    assert rows.max() < 0.2 * res and cols.min() > 0.8 * res
    # attribute v grows with the row index
    r = rasterize(QUAD_UV, QUAD_UV[:, 1:].astype(np.float32), QUAD_FACES, res)
    assert np.all(np.diff(r.values[:, 0, 0]) > 0)


def test_supersampling_antialiases_a_diagonal_edge(gl):
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])   # edge along the anti-diagonal
    ones = np.ones((3, 1), np.float32)
    r1 = rasterize(uv, ones, [[0, 1, 2]], 32, supersample=1)
    assert set(np.unique(r1.coverage)) <= {0.0, 1.0}
    r4 = rasterize(uv, ones, [[0, 1, 2]], 32, supersample=4)
    frac = r4.coverage[(r4.coverage > 0) & (r4.coverage < 1)]
    assert frac.size == 32                               # every texel the edge crosses
    # 6 samples below the diagonal; the 4 exactly on it go to one side by the fill rule
    assert set(np.unique(frac)) <= {6 / 16, 10 / 16}
    assert abs(r4.coverage.sum() - 0.5 * 32 * 32) <= 32 * 2 / 16
    other = rasterize(np.array([[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), ones, [[0, 1, 2]], 32,
                      supersample=4)
    np.testing.assert_array_equal(r4.coverage + other.coverage, 1.0)   # shared edge: once
    # values never see the background: the constant everywhere covered
    assert np.all(r4.values[r4.coverage > 0] == 1.0)


def test_tiling_gives_identical_results(gl):
    uv, attrs, faces = random_mesh(1500, np.random.default_rng(1))
    for ss, conservative in ((1, False), (4, False), (2, True)):
        one = rasterize(uv, attrs, faces, 150, supersample=ss, conservative=conservative)
        tiled = rasterize(uv, attrs, faces, 150, supersample=ss, conservative=conservative,
                          tile_size=16)
        again = rasterize(uv, attrs, faces, 150, supersample=ss, conservative=conservative,
                          tile_size=16)
        np.testing.assert_array_equal(tiled.values, one.values)
        np.testing.assert_array_equal(tiled.coverage, one.coverage)
        np.testing.assert_array_equal(again.values, tiled.values)     # deterministic
        np.testing.assert_array_equal(again.coverage, tiled.coverage)
        assert 0.5 < one.coverage.mean() < 1.0


def test_later_face_wins_where_faces_overlap(gl):
    uv = np.concatenate([QUAD_UV, QUAD_UV])
    attrs = np.repeat(np.array([[1.0], [2.0]], np.float32), 4, axis=0)
    faces = np.concatenate([QUAD_FACES, QUAD_FACES + 4])
    r = rasterize(uv, attrs, faces, 8, supersample=2)
    np.testing.assert_array_equal(r.values, 2.0)
    np.testing.assert_array_equal(r.coverage, 1.0)


def test_conservative_keeps_sub_texel_triangles(gl):
    # a triangle inside texel (row 2, col 3) that misses its centre (3.5, 2.5)
    px = np.array([[3.1, 2.1], [3.4, 2.1], [3.1, 2.4]])
    uv = px / 8.0
    attrs = np.array([[0.0], [1.0], [2.0]], np.float32)
    plain = rasterize(uv, attrs, [[0, 1, 2]], 8)
    assert plain.coverage.sum() == 0
    cons = rasterize(uv, attrs, [[0, 1, 2]], 8, conservative=True)
    expected = np.zeros((8, 8))
    expected[2, 3] = 1.0
    np.testing.assert_array_equal(cons.coverage, expected)
    assert 0.0 <= cons.values[2, 3, 0] <= 2.0            # the face's nearest point's value
    # a long sliver thinner than a texel stays connected
    sliver = np.array([[0.5, 10.2], [60.5, 10.35], [0.5, 10.3]]) / 64.0
    r = rasterize(sliver, np.ones((3, 1), np.float32), [[0, 1, 2]], 64, conservative=True)
    assert np.all(r.coverage[10, 0:60] == 1.0)
    assert np.count_nonzero(r.coverage) <= 64


def test_degenerate_and_empty_inputs(gl):
    flat = np.array([[0.1, 0.1], [0.5, 0.5], [0.9, 0.9]])  # zero area
    r = rasterize(flat, np.ones((3, 2), np.float32), [[0, 1, 2]], 16)
    assert r.coverage.sum() == 0 and r.values.shape == (16, 16, 2)
    r = rasterize(flat, np.ones((3, 1), np.float32), np.zeros((0, 3), int), (4, 5))
    assert r.values.shape == (4, 5, 1) and r.coverage.sum() == 0


def test_bad_inputs_are_refused_with_names():
    uv = QUAD_UV
    ones = np.ones((4, 1), np.float32)
    with pytest.raises(ValueError, match="uv"):
        rasterize(uv[:, :1], ones, QUAD_FACES, 8)
    with pytest.raises(ValueError, match="uv"):
        rasterize(np.where(uv == 0, np.nan, uv), ones, QUAD_FACES, 8)
    with pytest.raises(ValueError, match="attributes"):
        rasterize(uv, np.ones((3, 1)), QUAD_FACES, 8)
    with pytest.raises(ValueError, match="channels"):
        rasterize(uv, np.ones((4, 17)), QUAD_FACES, 8)
    with pytest.raises(ValueError, match="faces"):
        rasterize(uv, ones, QUAD_FACES + 2, 8)
    with pytest.raises(ValueError, match="faces"):
        rasterize(uv, ones, QUAD_FACES.astype(float), 8)
    with pytest.raises(ValueError, match="resolution"):
        rasterize(uv, ones, QUAD_FACES, 0)
    with pytest.raises(ValueError, match="supersample"):
        rasterize(uv, ones, QUAD_FACES, 8, supersample=0)
    with pytest.raises(ValueError, match="tile_size"):
        rasterize(uv, ones, QUAD_FACES, 8, tile_size=0)
    with pytest.raises(ValueError, match="width_px"):
        rasterize_lines(uv, [[0, 1]], 8, 0.0)
    with pytest.raises(ValueError, match="caps"):
        rasterize_lines(uv, [[0, 1]], 8, 1.0, caps="arrow")


# --------------------------------------------------------------------------- lines

def test_lines_cover_their_area_and_stay_connected(gl):
    res, width = 128, 3.0
    uv = np.array([[20.0, 64.0], [100.0, 64.0]]) / res
    butt = rasterize_lines(uv, [[0, 1]], res, width, caps="butt")
    assert butt.shape == (res, res) and butt.dtype == np.float32
    assert abs(butt.sum() - 80 * width) < 0.02 * 80 * width
    assert np.all(butt[64, 20:100] > 0) and np.all(butt[:50] == 0)
    square = rasterize_lines(uv, [[0, 1]], res, width, caps="square")
    assert abs(square.sum() - (80 + width) * width) < 0.02 * 80 * width
    rnd = rasterize_lines(uv, [[0, 1]], res, width, caps="round")
    assert abs(rnd.sum() - (80 * width + np.pi * (width / 2) ** 2)) < 0.02 * 80 * width
    # a thin diagonal polyline: connected, anti-aliased, union (not sum) at the joint
    pts = np.array([[10.0, 10.0], [60.0, 50.0], [120.0, 20.0]]) / res
    thin = rasterize_lines(pts, [[0, 1], [1, 2]], res, 0.75, supersample=4)
    assert thin.max() <= 1.0
    assert np.all(thin[:, 12:118].max(axis=0) > 0)       # no column of the path is skipped
    assert np.any((thin > 0) & (thin < 1))
    expected = 0.75 * (np.hypot(50, 40) + np.hypot(60, 30))
    assert abs(thin.sum() - expected) < 0.1 * expected
    assert rasterize_lines(pts, np.zeros((0, 2), int), res, 1.0).sum() == 0


# --------------------------------------------------------------------------- no EGL

def test_missing_egl_raises_with_install_hint(monkeypatch):
    def refuse(*args, **kwargs):
        raise RuntimeError("eglGetDisplay failed (simulated)")

    monkeypatch.setattr(context, "_CONTEXT", None)         # as in a fresh process
    try:
        import moderngl
    except ImportError:                                    # the real failure, then
        cause = "cannot be imported"
    else:
        monkeypatch.setattr(moderngl, "create_context", refuse)
        cause = "simulated"
    with pytest.raises(EGLUnavailable) as info:
        raster.gl_context()
    msg = str(info.value)
    for needed in ("libegl1", "libgl1-mesa-dri", "pip install 'moderngl", cause):
        assert needed in msg
    with pytest.raises(EGLUnavailable):
        rasterize(QUAD_UV, np.ones((4, 1)), QUAD_FACES, 8)
    assert isinstance(info.value, RuntimeError)
    monkeypatch.setitem(sys.modules, "moderngl", None)   # moderngl not installed
    with pytest.raises(EGLUnavailable, match="pip install"):
        raster.renderer_info()


def test_rasterize_without_moderngl_is_a_clear_error():
    code = (
        "import sys\n"
        "sys.modules['moderngl'] = None\n"
        "import numpy as np\n"
        "from baker.pipeline import raster\n"
        "try:\n"
        "    raster.rasterize(np.zeros((3, 2)), np.zeros((3, 1)), [[0, 1, 2]], 4)\n"
        "except raster.EGLUnavailable as exc:\n"
        "    print('EGLUnavailable:', exc)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    assert "EGLUnavailable:" in done.stdout and "moderngl" in done.stdout


def test_renderer_info_names_the_renderer(gl):
    info = raster.renderer_info()
    assert isinstance(info, str) and info
    assert raster.gl_context() is gl                     # one context per process
    assert images.RANGE_TOLERANCE < 1 / 65535
