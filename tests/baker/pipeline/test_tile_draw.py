"""Drawing a flat torus into its tile (baker.pipeline.tile_draw, baker.pipeline.tile):
periodic copies make the rasteriser wrap, the fill and the AO blur wrap, the material
sample plane faces +y with UVs 0…2."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from baker.pipeline import raster
from baker.pipeline.assembly import minimum_image, unwrap_corners
from baker.pipeline.maps import finish_maps
from baker.pipeline.settings import BakeSettings
from baker.pipeline.tile import TileSpec, sample_plane, tile_settings
from baker.pipeline.tile_draw import (fill_uncovered, periodic_copies, periodic_segments,
                                      seam_steps, wrap_offsets)
from conftest import egl_or_skip


def torus_grid(n: int, period=(1.0, 1.0), jitter: float = 0.0, seed: int = 0):
    """A regular triangulated n × n grid on the flat torus of ``period``: positions in
    [0, Lx) × [0, Ly) (z = 0), faces across the wrap included (2 n² faces, CCW)."""
    rng = np.random.default_rng(seed)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="xy")
    xy = np.stack([i.ravel(), j.ravel()], axis=1) + rng.uniform(-jitter, jitter, (n * n, 2))
    pos = np.zeros((n * n, 3))
    pos[:, :2] = np.mod(xy / n * np.asarray(period), np.asarray(period))
    v = lambda a, b: (b % n) * n + (a % n)  # noqa: E731
    faces = []
    for b in range(n):
        for a in range(n):
            faces.append((v(a, b), v(a + 1, b), v(a + 1, b + 1)))
            faces.append((v(a, b), v(a + 1, b + 1), v(a, b + 1)))
    return pos, np.asarray(faces, np.int64)


def _draw(pos, faces, values, period, hw, copies=True):
    corners = unwrap_corners(pos[faces], period)
    uv = (corners[..., :2] / np.asarray(period)).reshape(-1, 2)
    attr = values[faces].reshape(-1, values.shape[1]).astype(np.float32)
    if copies:
        uv, attr = periodic_copies(uv, attr)
    idx = np.arange(uv.shape[0]).reshape(-1, 3)
    return raster.rasterize(uv, attr, idx, hw, supersample=2)


def test_torus_grid_faces_have_their_true_shape_when_unwrapped():
    pos, faces = torus_grid(8)
    c = unwrap_corners(pos[faces], (1.0, 1.0))
    area = 0.5 * np.abs(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])[:, 2])
    assert np.allclose(area, 0.5 / 64)  # every face, the wrapped ones too
    assert np.isclose(area.sum(), 1.0)


@pytest.mark.parametrize("hw,period", [((64, 64), (1.0, 1.0)), ((32, 64), (2.0, 1.0))])
def test_periodic_copies_cover_the_tile_and_a_periodic_attribute_has_no_seam(hw, period):
    egl_or_skip()
    pos, faces = torus_grid(12, period, jitter=0.3, seed=3)
    x, y = pos[:, 0] / period[0], pos[:, 1] / period[1]
    # phases that put the border where the slope is below its mean (the check compares
    # the step across the wrap with the mean step)
    f = np.stack([np.sin(2 * np.pi * x + 1.2) * np.sin(2 * np.pi * y + 1.2)], axis=1)
    ras = _draw(pos, faces, f, period, hw)
    assert ras.coverage.min() > 0.999  # the whole tile, borders included
    for axis, (wrap, interior, near) in seam_steps(ras.values).items():
        assert wrap <= 1.2 * interior, axis
    # without the copies the faces across the wrap leave the border uncovered
    bare = _draw(pos, faces, f, period, hw, copies=False)
    assert bare.coverage.min() < 0.9


def test_seam_check_fails_on_a_map_that_does_not_tile():
    ramp = np.tile(np.linspace(0.0, 1.0, 64), (64, 1))
    (wx, ix, nx), (wy, iy, ny) = seam_steps(ramp)["x"], seam_steps(ramp)["y"]
    assert wx > 1.2 * ix and wx > 1.2 * nx  # the ramp jumps from 1 back to 0 across the wrap
    assert wy <= 1.2 * iy + 1e-12 and wy <= 1.2 * ny + 1e-12


def test_fill_wraps_across_the_border():
    vals = np.zeros((16, 16, 1), np.float32)
    cov = np.ones((16, 16), np.float32)
    vals[:, -1] = 5.0
    cov[:, :2] = 0.0                         # a hole along the left border …
    out = fill_uncovered(vals, cov, np.zeros(1, np.float32), 2)
    assert np.all(out[:, 0, 0] == 5.0)      # … filled from the right border, its neighbour
    assert np.all(out[:, 1, 0] == 0.0)      # … and from its other side
    far = fill_uncovered(vals, np.zeros_like(cov), np.full(1, 7.0, np.float32), 2)
    assert np.all(far == 7.0)                # nothing covered: the background


def test_ao_blur_wraps_on_a_tile():
    vals = np.zeros((64, 64, 9), np.float32)
    vals[..., 4] = 1.0
    vals[:, 0, 0] = 1.0                      # a crack along the left border
    vals[:, 0, 1] = 0.01
    s = BakeSettings(resolution=64, ao_radius_px=64.0)
    ao = finish_maps(vals, s, 0.01, wrap=True)["ao"].texels[..., 0]
    assert np.isclose(ao[:, -1].mean(), ao[:, 1].mean(), rtol=1e-5)  # symmetric about x = 0
    flat = finish_maps(vals, s, 0.01)["ao"].texels[..., 0]
    assert not np.isclose(flat[:, -1].mean(), flat[:, 1].mean(), rtol=1e-3)


def test_line_copies_reach_across_the_border():
    egl_or_skip()
    pts = np.array([[0.5, 0.999], [0.5, 1.05]])   # a segment leaving through the bottom
    pts2, idx, vals = periodic_segments(pts, np.array([[0, 1]]), np.ones((1, 1)), 2 / 64)
    cov = raster.rasterize_line_values(pts2, idx, vals, 64, 2.0, supersample=2).coverage
    assert cov[0, 31:33].max() > 0.4 and cov[-1, 31:33].max() > 0.4


@settings(max_examples=50, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.1, 2.0), st.floats(0.1, 2.0))
def test_minimum_image_and_wrap_offsets(dx, dy, lx, ly):
    d = minimum_image(np.array([[dx * lx, dy * ly, 0.25]]), (lx, ly))[0]
    assert abs(d[0]) <= 0.5 * lx + 1e-12 and abs(d[1]) <= 0.5 * ly + 1e-12 and d[2] == 0.25
    a = np.array([[0.1 * lx, 0.9 * ly]])
    b = np.mod(a + np.array([[dx * lx, dy * ly]]) * 0.45, (lx, ly))
    w = wrap_offsets(a, b, (lx, ly))
    step = b + w * np.array([lx, ly]) - a
    assert np.all(np.abs(step) <= 0.5 * np.array([lx, ly]) + 1e-9)


def test_sample_plane_is_two_by_two_tiles_facing_up():
    L = sample_plane((2.0, 1.0))
    assert L.uv.min() == 0.0 and L.uv.max() == 2.0
    assert np.allclose(np.ptp(L.positions, axis=0), [4.0, 0.0, 2.0])
    assert np.allclose(L.frames.normals, [0, 1, 0])
    assert np.allclose(L.frames.tangents, [1, 0, 0, 1])  # not mirrored
    # u runs along x, v along z, a tile's worth of UV per tile
    du = L.uv[1] - L.uv[0]
    dp = L.positions[1] - L.positions[0]
    assert np.allclose(dp, [du[0] * 2.0, 0, du[1] * 1.0])


def test_tile_settings_are_world_sized():
    t = TileSpec(size=2.0, aspect="2:1", resolution=512, triangles=4000, gap_width=0.01)
    assert t.period == (2.0, 1.0) and t.map_size(BakeSettings()) == (256, 512)
    s = tile_settings(BakeSettings(max_gap=0.6, wall_depth=1.5), t, h=0.02)
    assert s.resolution == 512 and s.sim_triangles == 4000
    assert np.isclose(s.max_gap * 0.02, 0.01)            # the gap in world units
    assert np.isclose(s.wall_depth / s.max_gap, 2.5)     # depth keeps its ratio
    with pytest.raises(ValueError, match="aspect"):
        TileSpec(aspect="3:1")
    with pytest.raises(ValueError, match="even width"):
        TileSpec(aspect="2:1", resolution=257)


def test_too_few_triangles_for_the_torus_is_refused_in_the_spec():
    from baker.pipeline.tile import min_triangles

    TileSpec(triangles=min_triangles(1))
    with pytest.raises(ValueError, match="10 edges across its short side"):
        TileSpec(aspect="2:1", triangles=min_triangles(1))
