"""Where a tile is cut open (baker.pipeline.tile_cut): the cyclic step profile gives the
seam check of every cut at once, the chosen cut minimises the worst map's ratio, and the
crack record moves with the maps exactly."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from baker.pipeline.maps import MAPS, BakedMap
from baker.pipeline.tile_cut import (choose_cut, cut_ratios, cut_steps, roll, roll_maps,
                                     shift_record)
from baker.pipeline.tile_draw import seam_steps
from sim import Simulation, periodic


@settings(max_examples=40, deadline=None)
@given(h=st.integers(3, 12), w=st.integers(3, 12), c=st.integers(1, 3),
       r=st.integers(0, 11), k=st.integers(0, 11), seed=st.integers(0, 2**16))
def test_the_profile_gives_the_seam_check_of_every_cut(h, w, c, r, k, seed):
    """Cut before row r and column k (the maps rolled there), the seam check's ratios are
    those :func:`cut_ratios` gives for index r of the rows' profile and k of the columns'."""
    t = np.random.default_rng(seed).random((h, w, c)).astype(np.float32)
    r, k = r % h, k % w
    s = seam_steps(roll(t, (r, k)))
    for axis, name, i in ((0, "y", r), (1, "x", k)):
        wrap, interior, _ = s[name]
        assert np.isclose(cut_ratios(cut_steps(t, axis))[i], wrap / interior, rtol=1e-5)


def test_the_cut_avoids_a_line_in_every_map_and_rows_and_columns_apart():
    rng = np.random.default_rng(0)
    a = rng.random((32, 48, 1)).astype(np.float32) * 0.1
    a[:, 0] += 1.0                                   # a line along the simulation's cut
    b = rng.random((32, 48, 3)).astype(np.float32) * 0.1
    b[5:7] += 1.0                                    # a band across it in another map
    flat = np.zeros((32, 48), np.float32)            # no say
    row, col = choose_cut([a, b, flat])
    assert col not in (0, 1) and row not in (5, 6, 7)
    for t in (a, b):
        for wrap, interior, _ in seam_steps(roll(t, (row, col))).values():
            assert wrap <= interior  # the lowest worst ratio: below the mean
    worst = np.maximum(cut_ratios(cut_steps(a, 1)), cut_ratios(cut_steps(b, 1)))
    assert col == int(np.argmin(worst))
    assert choose_cut([flat]) == (0, 0)


def test_roll_maps_moves_the_cut_texel_to_the_origin():
    spec = MAPS["crack_mask"]
    t = np.arange(4 * 6, dtype=np.float32).reshape(4, 6, 1) / 24
    m = roll_maps({"x": BakedMap(spec, t, "png16", (0.0, 1.0))}, (1, 2))["x"]
    assert m.texels[0, 0, 0] == t[1, 2, 0] and m.texels[-1, -1, 0] == t[0, 1, 0]
    assert m.range == (0.0, 1.0) and m.texels.flags.c_contiguous


def test_the_record_moves_with_the_cut_and_its_parameterisation_stays_exact():
    period = (2.0, 1.0)
    S = periodic.periodic_mesh(period, periodic.edge_for_triangles(period, 600), seed=4)
    res = Simulation(periodic.crack_mesh(S, period), 0).result()
    hw = (64, 128)
    moved = shift_record(res, (10, 100), hw)
    L = np.asarray(period)
    assert np.all((moved.positions[:, :2] >= 0) & (moved.positions[:, :2] < L))
    d = periodic.min_image(moved.positions - res.positions, period)[:, :2]
    want = periodic.min_image(np.array([[-100 * 2.0 / 128, -10 * 1.0 / 64, 0.0]]), period)
    assert np.allclose(d, want[:, :2])                              # one offset for all
    assert np.array_equal(moved.faces, res.faces)
    # corners rebuilt from the parameterisation are the unwrapped faces, whole periods apart
    P, F = periodic.cell_parameter_mesh(period)
    rebuilt = np.einsum("mkj,mjd->mkd", moved.corner_bary, P[F[moved.face_param]])
    faces = periodic.unwrapped_face_corners(moved.positions, moved.faces, period)
    off = (rebuilt - faces)[..., :2] / L
    assert np.allclose(off, np.rint(off), atol=1e-9)
    assert np.all(moved.corner_bary.min(axis=(1, 2)) > -0.5)
    back = shift_record(moved, (64 - 10, 128 - 100), hw)
    assert np.allclose(periodic.min_image(back.positions - res.positions, period), 0, atol=1e-12)
    assert shift_record(res, (0, 0), hw) is res
