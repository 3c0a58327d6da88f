"""The baking pipeline end to end, in memory, through real moderngl EGL contexts."""

from __future__ import annotations

import os

import numpy as np
import pytest
from conftest import egl_or_skip, shared_mesh

from baker.pipeline import assembly, maps, raster
from baker.pipeline import output_mesh as output_mesh_mod
from baker.pipeline.bake import bake
from baker.pipeline.load import load_mesh_arrays
from baker.pipeline.output_mesh import OutputMesh
from baker.pipeline.settings import BakeSettings, Pass
from baker.pipeline.tangents import tangent_frames
from sim import CrackMesh, SimParams, Simulation, UniformShrinkage, primitives
from sim.crack import CrackPolicy, crack_node

MUD = [Pass(SimParams(), (UniformShrinkage(1.0, jitter=0.05),))]


def texels(result, key: str):
    """(R, R, C) the texels of a baked map (what its file would store)."""
    return result.maps[key].texels


def plane_L(cells: int):
    """A flat square as both L and S (S = L): UV = (x + ½, ½ − y), glTF convention."""
    pos, faces = primitives.plane(cells, jitter=0.0)
    uv = np.column_stack([pos[:, 0] + 0.5, 0.5 - pos[:, 1]])
    fr = tangent_frames(pos, faces, uv)
    return OutputMesh(pos, faces, faces, uv, np.arange(len(pos)), fr), pos, faces


def test_one_straight_crack_is_a_line_in_the_mask():
    """A plane with one known straight crack (x = 0 from y = −0.3 to 0.3): the thin-line
    mask lies on that line within a texel and is zero elsewhere."""
    egl_or_skip()
    L, pos, faces = plane_L(16)
    mesh = CrackMesh(pos, faces)
    # crack the grid vertices on x = 0 from the bottom up (each continues the crack)
    line = [int(v) for v in np.argsort(pos[:, 1], kind="stable")
            if abs(pos[v, 0]) < 1e-12 and abs(pos[v, 1]) <= 0.3]
    for k, v in enumerate(line):
        v = max(int(c) for c in np.nonzero(mesh.root == v)[0])  # the newest copy
        crack_node(mesh, v, np.array([1.0, 0.0, 0.0]), 0.1, 0.85, CrackPolicy(), k + 1, 0.0)
    res = Simulation(mesh).result()
    assert res.crack_roots.shape[0] >= 8
    R = 128
    lines = assembly.crack_lines(L, res, BakeSettings(resolution=R, mask_mode="lines",
                                                      line_width_px=1.5, supersample=4))
    mask = lines.coverage
    cols = (np.arange(R) + 0.5) / R - 0.5  # x of texel centres
    rows = 0.5 - (np.arange(R) + 0.5) / R  # y of texel centres (v down)
    X, Y = np.meshgrid(cols, rows)
    on = mask > 0.5
    assert on.any()
    assert np.abs(X[on]).max() <= 1.0 / R + 1e-9, "mask off the crack line"
    assert np.all(mask[np.abs(X) > 2.5 / R] < 1e-6), "mask away from the crack"
    # every texel row along the crack has the line
    rows_hit = on.any(axis=1)
    assert rows_hit[np.abs(rows) < 0.28].all()
    # each line carries its edge's birth time (events 1, 2, … at times all 0 here: 0)
    assert np.abs(lines.values[..., 0]).max() == 0.0


def test_uncracked_flat_mesh_has_flat_normal_and_zero_depth():
    """S = L, no cracks: the normal map is (0.5, 0.5, 1.0) everywhere inside the islands."""
    egl_or_skip()
    L, pos, faces = plane_L(8)
    res = Simulation(CrackMesh(pos, faces)).result()
    draw = assembly.surface_and_walls(L, res, res.positions, np.zeros(len(pos)), None)
    ras = raster.rasterize(draw.uv, draw.attributes, draw.faces, 64, supersample=2)
    inside = ras.coverage > 0.999
    assert inside.mean() > 0.95
    n = ras.values[inside][:, maps.CH_NX:maps.CH_NZ + 1]
    np.testing.assert_allclose(0.5 * n + 0.5, np.tile([0.5, 0.5, 1.0], (len(n), 1)), atol=1e-6)
    np.testing.assert_allclose(ras.values[inside][:, maps.CH_DEPTH], 0.0, atol=1e-7)
    np.testing.assert_allclose(ras.values[inside][:, maps.CH_MASK], 0.0, atol=1e-7)


def _bake_shape(tmp_path_factory, kind: str, **overrides):
    egl_or_skip()
    if kind == "cube":
        import trimesh

        box = trimesh.creation.box((1.0, 1.0, 1.0))
        pos, faces = np.asarray(box.vertices), np.asarray(box.faces)
    else:
        pos, faces = primitives.icosphere(3)
        pos = pos * (1 + 0.01 * np.sin(7 * pos[:, :1] + 3 * pos[:, 1:2]))  # break symmetry
    m = load_mesh_arrays(pos, faces, name=kind)
    s = BakeSettings(resolution=256, supersample=2, sim_triangles=6000, output_faces=None,
                     **overrides)
    return bake(m, passes=MUD, settings=s, seed=3), s


@pytest.fixture(scope="module")
def cube_lines_bake(tmp_path_factory):
    return _bake_shape(tmp_path_factory, "cube", mask_mode="lines", line_width_px=1.5)


@pytest.fixture(scope="module")
def cube_bake(tmp_path_factory):
    return _bake_shape(tmp_path_factory, "cube")


@pytest.fixture(scope="module")
def sphere_bake(tmp_path_factory):
    return _bake_shape(tmp_path_factory, "sphere")


def sample(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Nearest-texel sample (glTF uv: row = v · H)."""
    h, w = img.shape[:2]
    x = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    y = np.clip((uv[:, 1] * h).astype(int), 0, h - 1)
    return img[y, x]


def test_bake_returns_every_map_in_memory(cube_bake):
    result, s = cube_bake
    assert set(result.maps) == set(maps.MAPS)
    for key, spec in maps.MAPS.items():
        m = result.maps[key]
        assert m.spec is spec and m.colorspace == "linear", key
        assert m.texels.shape == (s.resolution, s.resolution, spec.channels), key
        assert m.texels.dtype == np.float32 and np.isfinite(m.texels).all(), key
        if m.encoding != "exr":
            assert 0.0 <= m.texels.min() and m.texels.max() <= 1.0, key
    assert result.maps["depth"].encoding == "png16" and result.maps["crack_mask"].encoding == "png8"
    lo, hi = result.maps["depth"].range
    np.testing.assert_allclose(result.maps["depth"].values().max(), hi, rtol=1e-6)
    assert lo == 0.0 and hi > 0.0, "walls have depth"
    np.testing.assert_allclose(result.maps["normal"].values()[..., 2].max(), 1.0, atol=1e-6)
    assert texels(result, "crack_mask").max() > 0.5, "the cube cracked but the mask is empty"
    assert {"load", "unwrap", "simulate", "rasterize", "pad", "maps"} <= set(result.timings)


def test_bake_writes_nothing(tmp_path, monkeypatch):
    egl_or_skip()
    monkeypatch.chdir(tmp_path)
    pos, faces = primitives.plane(6, jitter=0.0)
    r = bake(load_mesh_arrays(pos, faces, name="p"), passes=MUD, seed=1,
             settings=BakeSettings(resolution=32, sim_triangles=400, output_faces=None))
    assert r.name == "p" and os.listdir(tmp_path) == []


@pytest.mark.parametrize("shape, max_angle", [("cube", 25.0), ("sphere", 8.0)])
def test_seams_agree_on_both_sides(shape, max_angle, request):
    """Points on UV seams: the mask, depth and world-space normal baked on both sides of
    every seam edge agree (the cube's normals bend over its bevelled edges, hence the
    wider angle there)."""
    result, s = request.getfixturevalue(f"{shape}_bake")
    L = result.L
    mask = texels(result, "crack_mask")[..., 0]
    depth = texels(result, "depth")[..., 0]
    nrm = texels(result, "normal")
    edges = {}
    for f, tri in enumerate(L.faces.tolist()):
        for k in range(3):
            edges.setdefault(tuple(sorted((tri[k], tri[(k + 1) % 3]))), []).append((f, k))
    diffs_m, diffs_d, diffs_n = [], [], []
    fr = L.frames
    for key, sides in edges.items():
        if len(sides) != 2:
            continue
        (f1, k1), (f2, k2) = sides
        a1, b1 = L.atlas_faces[f1, k1], L.atlas_faces[f1, (k1 + 1) % 3]
        a2, b2 = L.atlas_faces[f2, k2], L.atlas_faces[f2, (k2 + 1) % 3]
        if {a1, b1} == {a2, b2}:
            continue  # not a seam
        for t in np.linspace(0.2, 0.8, 4):
            vals = []
            for f, a, b in ((f1, a1, b1), (f2, a2, b2)):
                if L.vmapping[a] != key[0]:  # orient both sides the same way in 3-D
                    a, b = b, a
                uv = (1 - t) * L.uv[a] + t * L.uv[b]
                c = L.uv[L.atlas_faces[f]].mean(axis=0)
                uv = uv + (c - uv) * (0.75 / s.resolution) / max(np.linalg.norm(c - uv), 1e-12)
                ts = sample(nrm, uv[None])[0] * 2 - 1
                T = (1 - t) * fr.tangents[a, :3] + t * fr.tangents[b, :3]
                B = (1 - t) * fr.bitangents[a] + t * fr.bitangents[b]
                N = (1 - t) * fr.normals[a] + t * fr.normals[b]
                world = ts[0] * T + ts[1] * B + ts[2] * N
                vals.append((sample(mask, uv[None])[0], sample(depth, uv[None])[0],
                             world / np.linalg.norm(world)))
            diffs_m.append(abs(vals[0][0] - vals[1][0]))
            diffs_d.append(abs(vals[0][1] - vals[1][1]))
            diffs_n.append(np.degrees(np.arccos(np.clip(vals[0][2] @ vals[1][2], -1, 1))))
    diffs_m, diffs_d, diffs_n = map(np.array, (diffs_m, diffs_d, diffs_n))
    assert diffs_m.size >= 20
    assert np.mean(diffs_m < 0.3) > 0.85
    assert np.mean(diffs_d < 0.3) > 0.85
    assert np.median(diffs_n) < max_angle


def test_padding_leaves_no_background_near_islands(cube_bake):
    from scipy.ndimage import distance_transform_edt

    result, s = cube_bake
    pad = max(16 * s.resolution // 2048, 2)
    nrm = texels(result, "normal")
    cov = result.coverage
    near = (cov <= 0) & (distance_transform_edt(cov <= 0) <= pad)
    # background would be the neutral (0.5, 0.5, 1) *and* exactly so; dilated texels copy
    # their island's values, which on a cracked cube are not all exactly neutral
    assert near.any()
    filled = np.abs(nrm[near] - [0.5, 0.5, 1.0]).max(axis=1) > 1e-3
    island_vals = np.abs(nrm[cov > 0.999] - [0.5, 0.5, 1.0]).max(axis=1) > 1e-3
    assert filled.mean() > 0.5 * island_vals.mean()


def test_parameterisation_samples_back_cell_values(cube_bake):
    """Sampling L's atlas at the UV of an S face centre gives that face's baked value."""
    result, s = cube_bake
    res, L = result.sim, result.L
    cell = texels(result, "cell_id")
    uv = np.einsum("mkj,mjd->mkd", res.corner_bary, L.uv[L.atlas_faces[res.face_param]])
    centre = uv.mean(axis=1)
    from sim import post

    expected = assembly.cell_values(post.cells(res))
    got = sample(cell[..., 0], centre)
    # faces away from cracks (a texel there may mix two cells)
    from scipy.spatial import cKDTree

    cracked = np.nonzero(res.vertex_flags & 4)[0]
    h = np.linalg.norm(res.positions[res.faces[:, 1]] - res.positions[res.faces[:, 0]], axis=1).mean()
    dist, _ = cKDTree(res.positions[cracked]).query(res.positions[res.faces].mean(axis=1))
    ok = dist > 3 * h
    assert ok.sum() > 100
    assert np.mean(np.abs(got[ok] - expected[ok]) < 2e-3) > 0.9


def test_same_input_same_maps():
    egl_or_skip()
    pos, faces = primitives.plane(6, jitter=0.0)
    m = load_mesh_arrays(pos, faces, name="p")
    s = BakeSettings(resolution=64, supersample=2, sim_triangles=1500, output_faces=None)
    a = bake(m, passes=MUD, settings=s, seed=5)
    b = bake(m, passes=MUD, settings=s, seed=5)
    for key in a.maps:
        np.testing.assert_array_equal(a.maps[key].texels, b.maps[key].texels, err_msg=key)
        assert a.maps[key].range == b.maps[key].range, key
    np.testing.assert_array_equal(a.sim.crack_roots, b.sim.crack_roots)


def test_missing_egl_is_a_clear_error(monkeypatch, tmp_path):
    import baker  # noqa: F401  (the package imports without a context)

    def broken():
        raise raster.EGLUnavailable("no EGL: install libegl1 and libgl1-mesa-dri")

    monkeypatch.setattr(raster.context, "gl_context", broken)
    pos, faces = primitives.plane(4, jitter=0.0)
    m = load_mesh_arrays(pos, faces, name="p")
    with pytest.raises(raster.EGLUnavailable, match="libegl1"):
        bake(m, passes=MUD,
             settings=BakeSettings(resolution=32, sim_triangles=200, output_faces=None))


def test_crack_crossing_a_seam_continues_in_both_charts(cube_lines_bake):
    """A crack that crosses a UV seam is baked on both sides: at every S vertex a crack
    passes through that has UVs in several charts, the mask is set at each of them.
    (Thin-line mode, so that every crack shows however little it opened; in gap mode
    cracks born late open less than a texel, as in the paper's widening.)"""
    result, s = cube_lines_bake
    res, L = result.sim, result.L
    mask = texels(result, "crack_mask")[..., 0]
    uv = np.einsum("mkj,mjd->mkd", res.corner_bary, L.uv[L.atlas_faces[res.face_param]])
    # crack vertices the crack passes through (two or more crack edges: not a tip)
    degree = np.bincount(res.crack_roots.ravel(), minlength=len(res.positions))
    crack = ((res.vertex_flags & 4) != 0) & (degree[res.vertex_root] >= 2)
    on_seam = []
    for f, tri in enumerate(res.faces.tolist()):
        for k, v in enumerate(tri):
            if crack[v]:
                on_seam.append((res.vertex_root[v], tuple(np.round(uv[f, k], 6)), f, k))
    by_root: dict[int, set] = {}
    for r, key, f, k in on_seam:
        by_root.setdefault(int(r), {})[key] = (f, k)
    crossing = [d for d in by_root.values() if len(d) >= 2]  # one point, several UVs
    assert len(crossing) >= 5, "expected cracks crossing the cube's seams"
    vals = []
    for d in crossing:
        for f, k in d.values():  # one texel into the chart, toward the S face's centre
            c = uv[f].mean(axis=0)
            p = uv[f, k] + (c - uv[f, k]) / max(np.linalg.norm(c - uv[f, k]) * s.resolution, 1.0)
            vals.append(max(sample(mask, np.array([uv[f, k]]))[0], sample(mask, p[None])[0]))
    assert np.mean(np.array(vals) > 0.3) > 0.9


def test_keep_uvs_bakes_into_the_inputs_own_atlas(tmp_path):
    """An artist's mesh with UVs kept as L: the output mesh's UVs are the input's."""
    egl_or_skip()
    fuze = shared_mesh("fuze.obj")
    from baker.pipeline.load import load_mesh

    mesh = load_mesh(fuze)
    s = BakeSettings(resolution=128, supersample=1, sim_triangles=4000, keep_uvs=True)
    r = bake(mesh, passes=MUD, settings=s, seed=2)
    np.testing.assert_array_equal(r.L.uv, mesh.uv)
    np.testing.assert_array_equal(r.L.atlas_faces, mesh.faces)
    cov_in = r.coverage > 0.5
    assert cov_in.mean() > 0.1
    assert texels(r, "crack_mask")[..., 0][cov_in].max() > 0.5


def test_overlapping_atlas_is_reported(monkeypatch, tmp_path):
    """An atlas xatlas could not untangle does not stop the bake but is reported."""
    egl_or_skip()
    import dataclasses

    real = output_mesh_mod.unwrap

    def overlapping(*a, **kw):
        return dataclasses.replace(real(*a, **kw), overlapping_faces=3)

    monkeypatch.setattr(output_mesh_mod, "unwrap", overlapping)
    pos, faces = primitives.icosphere(1)
    m = load_mesh_arrays(pos * (1 + 0.01 * pos[:, :1]), faces, name="ball")
    r = bake(m, passes=MUD, settings=BakeSettings(resolution=32, sim_triangles=400))
    assert any("3 faces overlap" in w for w in r.warnings)


@pytest.mark.parametrize("bake_fixture", ["cube_bake", "cube_lines_bake"])
def test_crack_age_is_each_cracks_birth_time_and_zero_elsewhere(bake_fixture, request):
    """Issue 11, part 4: the crack-age map is an artist's map — on crack texels the
    normalised birth time of that crack, 0 off the cracks (documented), no field
    interpolated between cracks (which had star-shaped spikes).  Every crack texel holds a
    value between the birth times of the crack edges within a few texels of it (a texel
    where two edges of different ages meet blends them; wide walls reach farther), most
    hold one exactly."""
    from scipy.spatial import cKDTree

    from baker.package.cracks import crack_curves

    result, s = request.getfixturevalue(bake_fixture)
    age = result.maps["crack_age"].values()[..., 0]
    mask = result.maps["crack_mask"].values()[..., 0]
    times = assembly.crack_ages(result.sim)
    assert times.size and times.max() == 1.0
    assert np.all(age[mask == 0] == 0.0)
    on = np.argwhere(mask > 0.25)
    assert on.shape[0] > 200
    _, uv, edges = crack_curves(result)  # each crack edge in the atlas, in edge order
    t = np.linspace(0.0, 1.0, 9)[:, None, None]
    pts = ((1 - t) * uv[edges[:, 0]] + t * uv[edges[:, 1]]) * s.resolution  # texel units
    owner = np.tile(np.arange(edges.shape[0]), 9)
    tree = cKDTree(pts.reshape(-1, 2))
    centres = on[:, ::-1] + 0.5  # (x, y) of each crack texel (v down = row)
    near = tree.query_ball_point(centres, 4.0)
    lo = np.array([times[owner[n]].min() if n else np.nan for n in near])
    hi = np.array([times[owner[n]].max() if n else np.nan for n in near])
    a = age[on[:, 0], on[:, 1]]
    found = ~np.isnan(lo)
    assert found.mean() > 0.95  # (walls of wide gaps reach a little farther)
    tol = 2.0 / 65535  # png16
    within = (a[found] >= lo[found] - tol) & (a[found] <= hi[found] + tol)
    assert within.mean() > 0.99
    exact = np.abs(a[:, None] - np.unique(times)[None]).min(axis=1) < tol
    assert exact.mean() > 0.6


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_a_mesh_bakes_to_the_same_maps_at_any_scale(scale):
    """Every tolerance follows the mesh's size (weld, area, atlas density, sim element
    size, gap width, wall depth; the simulation runs at unit size): the same sphere at
    1e-6 or 1e6 units bakes to the maps it bakes to at unit size, its depth range in its
    own units."""
    egl_or_skip()
    import trimesh

    sphere = trimesh.creation.icosphere(2)
    s = BakeSettings(resolution=64, supersample=1, sim_triangles=1200, output_faces=None)

    def one(k):
        return bake(load_mesh_arrays(sphere.vertices * k, sphere.faces), passes=MUD,
                    settings=s, seed=3)

    ref, other = one(1.0), one(scale)
    assert ref.sim.n_events == other.sim.n_events > 10
    for key, m in ref.maps.items():
        np.testing.assert_allclose(other.maps[key].texels, m.texels, atol=1e-5, err_msg=key)
    lo, hi = other.maps["depth"].range
    assert hi == pytest.approx(ref.maps["depth"].range[1] * scale, rel=1e-6) and hi > 0
    np.testing.assert_allclose(other.openings, ref.openings * scale, rtol=1e-6,
                               atol=1e-12 * scale)
