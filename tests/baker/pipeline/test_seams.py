"""Seams: bilinear sampling at chart borders reads only the chart's own texels (no
background, no neighbouring chart), cracks along a border are not smeared across the
padding, and split vertices whose UV frames agree share one tangent."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import egl_or_skip
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from baker.pipeline import pad, raster
from baker.pipeline.bake import bake
from baker.pipeline.load import load_mesh_arrays
from baker.pipeline.settings import BakeSettings, Pass
from baker.pipeline.tangents import tangent_frames
from sim import SimParams, UniformShrinkage, primitives

MUD = [Pass(SimParams(), (UniformShrinkage(1.0, jitter=0.05),))]


def chart_ids(L) -> np.ndarray:
    """(m,) the UV chart of each atlas face (faces sharing an atlas vertex)."""
    f = L.atlas_faces
    m = f.shape[0]
    inc = coo_matrix((np.ones(3 * m), (np.repeat(np.arange(m), 3), f.ravel())),
                     shape=(m, L.uv.shape[0])).tocsr()
    return connected_components(inc @ inc.T, directed=False)[1]


def border_points(L, per_edge: int = 6):
    """Points on every chart-border edge (atlas edges of one face): (P, 2) uv and (P,)
    the face they border."""
    edges: dict = {}
    for fi, t in enumerate(L.atlas_faces.tolist()):
        for k in range(3):
            edges.setdefault(tuple(sorted((t[k], t[(k + 1) % 3]))), []).append(fi)
    pts, owner = [], []
    for (a, b), fs in edges.items():
        if len(fs) == 1:
            for s in np.linspace(0.05, 0.95, per_edge):
                pts.append((1 - s) * L.uv[a] + s * L.uv[b])
                owner.append(fs[0])
    return np.asarray(pts), np.asarray(owner)


def footprints(uv: np.ndarray, R: int) -> np.ndarray:
    """(P, 4, 2) the (row, col) texels a bilinear sample at each uv reads."""
    p = uv * R - 0.5
    x0, y0 = np.floor(p[:, 0]).astype(int), np.floor(p[:, 1]).astype(int)
    out = np.stack([np.stack([y0 + dy, x0 + dx], axis=1) for dy in (0, 1) for dx in (0, 1)], 1)
    return np.clip(out, 0, R - 1)


@pytest.fixture(scope="module")
def sphere_bake():
    egl_or_skip()
    pos, faces = primitives.icosphere(3)
    pos = pos * (1 + 0.01 * np.sin(7 * pos[:, :1] + 3 * pos[:, 1:2]))
    s = BakeSettings(resolution=192, sim_triangles=4000, output_faces=None)
    return bake(load_mesh_arrays(pos, faces, name="sphere"), passes=MUD, settings=s, seed=2)


def test_bilinear_samples_at_chart_borders_read_only_their_own_chart(sphere_bake):
    """Every texel a bilinear sample on a chart's border reads is covered by that chart or
    padded from it (never background, never a neighbouring chart's texel)."""
    r = sphere_bake
    L, R = r.L, r.settings.resolution
    cid = chart_ids(L)
    m = L.atlas_faces.shape[0]
    ids = raster.rasterize(L.uv[L.atlas_faces].reshape(-1, 2),
                           np.repeat(cid.astype(np.float32), 3)[:, None],
                           np.arange(3 * m).reshape(m, 3), R, supersample=4)
    # the chart each texel belongs to (covered) or is padded from (nearest covered)
    owner = pad.dilate(ids.values[..., 0], ids.coverage, R, fill_all=True)
    uv, face = border_points(L)
    assert uv.shape[0] > 500
    fp = footprints(uv, R)
    read = owner[fp[..., 0], fp[..., 1]]
    np.testing.assert_array_equal(read, np.repeat(cid[face][:, None].astype(np.float32), 4, 1))
    dist = ndimage.distance_transform_edt(r.coverage <= 0)
    assert dist[fp[..., 0], fp[..., 1]].max() <= r.settings.padding  # padded, not background


def test_cracks_along_a_border_reach_only_the_bilinear_footprint(sphere_bake):
    """In the padding, crack texels (mask > 0) lie within FOOTPRINT_PX of an island; the
    rest of the padding holds the nearest crack-free surface (mask 0, depth 0)."""
    r = sphere_bake
    mask = r.maps["crack_mask"].values()[..., 0]
    depth = r.maps["depth"].values()[..., 0]
    dist = ndimage.distance_transform_edt(r.coverage <= 0)
    far = (dist > pad.FOOTPRINT_PX) & (dist <= r.settings.padding)
    near = (dist > 0) & (dist <= pad.FOOTPRINT_PX)
    assert far.sum() > 100
    assert np.any(mask[near] > 0.5)  # some crack meets a border and is padded by 2 px
    np.testing.assert_array_equal(mask[far], 0.0)
    np.testing.assert_allclose(depth[far], 0.0, atol=1e-6 * max(depth.max(), 1e-12))


def test_dilate_crack_free_copies_the_border_then_the_surface_beside_it():
    """A covered strip whose last column is a crack: the first FOOTPRINT_PX padded columns
    copy the crack column, farther ones the nearest crack-free texel, beyond the padding
    the background."""
    v = np.zeros((8, 20, 2), np.float32)
    cov = np.zeros((8, 20), np.float32)
    cov[:, :6] = 1.0
    v[:, :6, 0] = 0.25                   # surface value
    v[:, 5, 0], v[:, 5, 1] = 0.9, 1.0    # the crack along the border (column 5)
    out = pad.dilate_crack_free(v, cov, 8, v[..., 1], background=np.array([-1, -1]))
    np.testing.assert_array_equal(out[:, :6], v[:, :6])
    np.testing.assert_array_equal(out[:, 6:8, 1], 1.0)   # footprint: the crack copied
    np.testing.assert_array_equal(out[:, 8:14, 1], 0.0)  # beyond: the surface beside it
    np.testing.assert_array_equal(out[:, 8:14, 0], 0.25)
    np.testing.assert_array_equal(out[:, 14:], -1.0)     # beyond the padding


def cylinder(n: int = 16, mirror: bool = False):
    """An open cylinder of n segments with a seam at angle 0: its vertices split, u = 0 on
    one side and u = 1 on the other (``mirror``: u runs back to 0 on the second half, so
    the seam is mirrored).  The UVs of the other vertices are jittered, so each side's
    own tangent at the seam differs."""
    rng = np.random.default_rng(5)
    k = np.arange(n + 1)
    ang = 2 * np.pi * k / n
    u = np.where(k <= n // 2, k / n, (n - k) / n) if mirror else k / n
    pos, uv, grp = [], [], []
    for row, z in enumerate((0.0, 1.0)):
        for i in range(n + 1):
            j = (0.0, 0.0) if i in (0, n) else (rng.uniform(-0.2, 0.2) / n, rng.uniform(-0.03, 0.03))
            pos.append((np.cos(ang[i]), np.sin(ang[i]), z))
            uv.append((0.1 + 0.8 * u[i] + j[0], 0.9 - 0.8 * z + j[1]))
            grp.append(row * n + (i % n))
    faces = []
    for i in range(n):
        a, b, c, d = i, i + 1, n + 1 + i, n + 2 + i
        faces += [(a, b, d), (a, d, c)]
    return np.asarray(pos), np.asarray(faces), np.asarray(uv), np.asarray(grp)


def test_tangents_are_identical_across_a_wrap_seam_and_kept_across_a_mirror():
    """The wrap seam's copies (the parameterisation continues across it) get one frame;
    a mirrored seam's copies keep their own, opposite tangents and handedness."""
    n = 16
    pos, faces, uv, grp = cylinder(n)
    fr = tangent_frames(pos, faces, uv, group=grp)
    seam_a, seam_b = [0, n + 1], [n, 2 * n + 1]  # the u = 0 and u = 1 copies, both rows
    np.testing.assert_allclose(fr.tangents[seam_a], fr.tangents[seam_b], atol=1e-12)
    np.testing.assert_allclose(fr.bitangents[seam_a], fr.bitangents[seam_b], atol=1e-12)
    # without sharing they differ (each copy sees only its own side's faces)
    alone = tangent_frames(pos, faces, uv, group=np.arange(len(pos)))
    assert np.abs(alone.tangents[seam_a, :3] - alone.tangents[seam_b, :3]).max() > 1e-3
    pos, faces, uv, grp = cylinder(n, mirror=True)
    fr = tangent_frames(pos, faces, uv, group=grp)
    assert np.all(np.einsum("ij,ij->i", fr.tangents[seam_a, :3], fr.tangents[seam_b, :3]) < -0.9)
    assert np.all(fr.tangents[seam_a, 3] == -fr.tangents[seam_b, 3])
