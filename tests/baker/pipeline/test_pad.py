"""Edge padding (baker.pipeline.pad): the padding size and the nearest-texel fill, on a
real raster."""

from __future__ import annotations

import numpy as np
import pytest

from baker.pipeline.pad import dilate, padding_for
from baker.pipeline.raster import rasterize


def test_padding_for_scales_with_resolution():
    assert padding_for(2048) == 16
    assert padding_for(4096) == 32
    assert padding_for(1024) == 8
    assert padding_for(1000) == 8                        # rounded up
    assert padding_for(64) == 3 and padding_for(1) == 3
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
