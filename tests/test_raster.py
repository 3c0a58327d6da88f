"""Rasterisation in UV space (baker.raster) and texture files (baker.textures).

Real EGL contexts throughout (Mesa's llvmpipe on CI); the GL tests skip only when
:class:`baker.raster.EGLUnavailable` is raised, with its message as the reason.
"""

from __future__ import annotations

import os
import struct
import subprocess
import sys

import numpy as np
import pytest

from baker import raster, textures
from baker.raster import EGLUnavailable, rasterize, rasterize_lines
from baker.textures import dilate, padding_for, read_image, write_exr, write_png8, write_png16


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


# --------------------------------------------------------------------------- dilation

def test_padding_for_scales_with_resolution():
    assert padding_for(2048) == 16
    assert padding_for(4096) == 32
    assert padding_for(1024) == 8
    assert padding_for(1000) == 8                        # rounded up
    assert padding_for(64) == 2 and padding_for(1) == 2
    assert padding_for((1024, 2048)) == 16


def test_dilate_fills_the_padding_from_the_nearest_island_texel(gl):
    res, pad = 64, 5
    rng = np.random.default_rng(3)
    islands = np.array([[[0.1, 0.1], [0.4, 0.12], [0.2, 0.45]],
                        [[0.6, 0.5], [0.9, 0.55], [0.7, 0.9]]])
    uv = islands.reshape(-1, 2)
    attrs = rng.random((6, 3)).astype(np.float32) + 1.0  # background 0 is distinguishable
    r = rasterize(uv, attrs, np.arange(6).reshape(2, 3), res, supersample=2)
    out = dilate(r.values, r.coverage, pad)
    assert out.shape == r.values.shape and out.dtype == r.values.dtype
    island = r.coverage > 0
    np.testing.assert_array_equal(out[island], r.values[island])   # islands unchanged
    ys, xs = np.nonzero(island)
    empty = np.argwhere(~island)
    d2 = (empty[:, :1] - ys[None]) ** 2 + (empty[:, 1:] - xs[None]) ** 2
    nearest = d2.min(axis=1)
    filled = 0
    for (i, j), row, dmin in zip(empty, d2, nearest):
        if dmin <= pad * pad:
            # equals the value of (one of) its nearest covered texels, never background
            candidates = r.values[ys[row == dmin], xs[row == dmin]]
            assert np.any(np.all(candidates == out[i, j], axis=1))
            assert np.all(out[i, j] >= 1.0)
            filled += 1
        else:
            assert np.all(out[i, j] == 0.0)              # beyond the padding: untouched
    assert filled > 100
    everywhere = dilate(r.values, r.coverage, pad, fill_all=True)
    assert np.all(everywhere >= 1.0)
    # scalar maps, and maps with nothing covered
    np.testing.assert_array_equal(dilate(r.coverage, r.coverage, pad)[island], r.coverage[island])
    blank = np.zeros((8, 8), np.float32)
    np.testing.assert_array_equal(dilate(blank, blank, 3), blank)
    with pytest.raises(ValueError, match="coverage"):
        dilate(r.values, r.coverage[:10], pad)


# --------------------------------------------------------------------------- files

def png_chunks(path):
    """Chunk types of a PNG file, in order (walks the chunk list)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, types = 8, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        types.append(data[pos + 4:pos + 8].decode("ascii"))
        pos += 12 + length
    assert types[0] == "IHDR" and types[-1] == "IEND"
    return types


COLOUR_CHUNKS = {"sRGB", "gAMA", "cHRM", "iCCP"}


def test_png8_round_trip_and_colour_chunks(tmp_path):
    rng = np.random.default_rng(5)
    img = rng.random((9, 13, 4)).astype(np.float32)
    for channels in (1, 2, 3, 4):
        for cs in ("sRGB", "linear", "raw"):
            p = tmp_path / f"c{channels}_{cs}.png"
            write_png8(p, img[:, :, :channels], cs)
            back, attrs = read_image(p)
            assert back.shape == (9, 13, channels) and attrs["bitdepth"] == 8
            assert np.abs(back - img[:, :, :channels]).max() <= 0.5 / 255 + 1e-7
            chunks = set(png_chunks(p))
            assert "tIME" not in chunks
            if cs == "sRGB":
                assert "sRGB" in chunks
            else:
                assert not chunks & COLOUR_CHUNKS, chunks
    # uint8 input is written as is
    u8 = (rng.random((4, 5, 3)) * 255).astype(np.uint8)
    write_png8(tmp_path / "u8.png", u8, "raw")
    back, _ = read_image(tmp_path / "u8.png")
    np.testing.assert_array_equal(np.rint(back * 255).astype(np.uint8), u8)


def test_png16_and_exr_round_trip(tmp_path):
    rng = np.random.default_rng(6)
    img = rng.random((11, 7, 3)).astype(np.float32)
    write_png16(tmp_path / "h.png", img[:, :, 0], "linear")
    back, attrs = read_image(tmp_path / "h.png")
    assert back.shape == (11, 7, 1) and attrs["bitdepth"] == 16
    assert np.abs(back[:, :, 0] - img[:, :, 0]).max() <= 1 / 65535
    assert not set(png_chunks(tmp_path / "h.png")) & COLOUR_CHUNKS
    write_png16(tmp_path / "c.png", img, "sRGB")
    assert "sRGB" in png_chunks(tmp_path / "c.png")
    hdr = np.concatenate([img * 100 - 20, img[:, :, :1]], axis=2).astype(np.float32)
    for cs, tag in (("linear", "lin_rec709_scene"), ("raw", "data")):
        write_exr(tmp_path / f"d_{cs}.exr", hdr, cs)
        back, attrs = read_image(tmp_path / f"d_{cs}.exr")
        np.testing.assert_array_equal(back, hdr)
        assert attrs["oiio:ColorSpace"] == tag and attrs["bitdepth"] == 32
    write_exr(tmp_path / "y.exr", hdr[:, :, 0], "raw")
    back, attrs = read_image(tmp_path / "y.exr")
    np.testing.assert_array_equal(back[:, :, 0], hdr[:, :, 0])


def test_writers_are_byte_deterministic(tmp_path):
    img = np.random.default_rng(7).random((16, 16, 3)).astype(np.float32)
    for name, write, cs in (("a.png", write_png8, "sRGB"), ("b.png", write_png16, "raw"),
                            ("c.exr", write_exr, "linear")):
        write(tmp_path / name, img, cs)
        first = (tmp_path / name).read_bytes()
        write(tmp_path / name, img, cs)                  # over an existing file
        write(tmp_path / ("again_" + name), img, cs)
        assert (tmp_path / name).read_bytes() == first
        assert (tmp_path / ("again_" + name)).read_bytes() == first
    exr = (tmp_path / "c.exr").read_bytes()
    assert b"capDate" not in exr and b"DateTime" not in exr   # nothing from the clock
    assert sorted(os.listdir(tmp_path)) == ["a.png", "again_a.png", "again_b.png",
                                            "again_c.exr", "b.png", "c.exr"]


def test_writers_leave_nothing_behind_on_failure(tmp_path):
    img = np.zeros((4, 4, 3), np.float32)
    for write in (write_png8, write_png16, write_exr):
        with pytest.raises(OSError):
            write(tmp_path / "missing" / "x.png", img, "raw")
        (tmp_path / "isdir.png").mkdir(exist_ok=True)
        with pytest.raises(OSError):                     # the rename onto a folder fails
            write(tmp_path / "isdir.png", img, "raw")
        assert sorted(os.listdir(tmp_path)) == ["isdir.png"]
        assert os.listdir(tmp_path / "isdir.png") == []
    with pytest.raises(ValueError, match="colorspace"):
        write_png8(tmp_path / "x.png", img, "srgb")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        write_png8(tmp_path / "x.png", img + 2.0, "raw")
    with pytest.raises(ValueError, match="finite"):
        write_exr(tmp_path / "x.exr", img * np.nan, "raw")
    with pytest.raises(ValueError, match="C ≤ 4"):
        write_png16(tmp_path / "x.png", np.zeros((4, 4, 5)), "raw")
    with pytest.raises(OSError, match="nothing.png"):
        read_image(tmp_path / "nothing.png")
    assert sorted(os.listdir(tmp_path)) == ["isdir.png"]


# --------------------------------------------------------------------------- no EGL

def test_missing_egl_raises_with_install_hint(monkeypatch):
    def refuse(*args, **kwargs):
        raise RuntimeError("eglGetDisplay failed (simulated)")

    monkeypatch.setattr(raster, "_CONTEXT", None)          # as in a fresh process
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


def test_modules_import_without_moderngl_or_openimageio():
    code = (
        "import sys\n"
        "sys.modules['moderngl'] = None\n"
        "sys.modules['OpenImageIO'] = None\n"
        "import numpy as np\n"
        "import baker.raster, baker.textures\n"
        "assert baker.textures.padding_for(2048) == 16\n"
        "try:\n"
        "    baker.raster.rasterize(np.zeros((3, 2)), np.zeros((3, 1)), [[0, 1, 2]], 4)\n"
        "except baker.raster.EGLUnavailable as exc:\n"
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
    assert textures.RANGE_TOLERANCE < 1 / 65535
